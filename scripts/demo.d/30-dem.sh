#!/usr/bin/env bash
# Demo stage 30: DEM free-fall check (thesis Section 6.6, Figure 6.9). A 4 mm glass bead (the sample
# frames' particle) dropped onto a plate from a few heights, with the dynamic law and with constant
# e = 0.7, 0.8, 0.9, 1.0; the law is $DEMO_OUT/fit/table.json when the fitting stage wrote it, else the
# thesis's table; the measured bounces of $DEMO_OUT/track/dataset.csv go on the plot when present.
# Env: COR (the cor binary), COR_SOURCE (repo root), DEMO_OUT (output directory).
set -euo pipefail
: "${COR:?path of the cor binary}" "${COR_SOURCE:?repository root}" "${DEMO_OUT:?output directory}"
out="$DEMO_OUT/dem"
mkdir -p "$out"

args=(--diameter-mm 4 --density 2500 --kn 1e4 --heights 0.02,0.05,0.1,0.2,0.4,0.7,1.0,1.5
      --constant-cor 0.7,0.8,0.9,1.0 --out "$out")
table="$DEMO_OUT/fit/table.json"
if [[ -f "$table" ]]; then
  args+=(--table "$table"); law="fitted table $table"
else
  law="the thesis's default table (no $table)"
fi
plate=steel
dataset="$DEMO_OUT/track/dataset.csv"
if [[ -f "$dataset" ]]; then
  args+=(--dataset "$dataset")
  # The plate of the measured bounces, when the dataset says so.
  from_dataset=$(python3 - "$dataset" <<'PY' 2>/dev/null || true
import csv, sys
rows = csv.DictReader(line for line in open(sys.argv[1]) if not line.startswith("#"))
for row in rows:
    print(row.get("plate_material", "")); break
PY
)
  [[ -n "$from_dataset" ]] && plate=$from_dataset
fi
echo "dem freefall: 4 mm glass bead on $plate, dynamic law from $law"
"$COR" dem freefall "${args[@]}" --pair "glass:$plate" > "$out/freefall.txt"
# Short summary: the dynamic law's rows and the constants at one height.
awk 'NR == 1 || /^table/ || (/^constant/ && $3 == "0.2000")' "$out/freefall.txt" | sed 's/^/  /'
echo "  full table: $out/freefall.txt; $out/freefall.csv; plot $out/freefall.png"
