#!/usr/bin/env bash
# Demo stage 20: fit the dynamic restitution law.
#  1. the synthetic sample dataset (Table 6.1's pairs, thesis law + noise) -> $DEMO_OUT/fit/table.json,
#     the coefficient table the DEM stage reads;
#  2. if the tracker stage left $DEMO_OUT/track/dataset.csv (a few bounces of a glass bead at room
#     temperature), the same fit on it with the table of step 1 as prior: with so few points the fit
#     keeps what it cannot identify from the prior and reports the law's residuals on the new bounces.
# Env: COR (the cor binary), COR_SOURCE (repo root), DEMO_OUT (output directory).
set -euo pipefail
: "${COR:?path of the cor binary}" "${COR_SOURCE:?repository root}" "${DEMO_OUT:?output directory}"
out="$DEMO_OUT/fit"
mkdir -p "$out"

echo "fit: synthetic sample dataset (SYNTHETIC: drawn from the thesis law with noise)"
"$COR" fit "$COR_SOURCE/data_samples/fitting/synthetic_dataset.csv" --out "$out" > "$out/summary.txt"
grep -E "^cor fit|^  band|RMSE .* R2|^  (glass|polypropylene) |^Overall|^Fitted" "$out/summary.txt" || true
echo "  full summary: $out/summary.txt; table for the DEM: $out/table.json"
echo "  law at glass/steel, 1.4 and 5.4 m/s, 200 C (from the fitted table):"
"$COR" eval --table "$out/table.json" --pair glass:steel --v 1.4,5.4 --temperature-K 473.15 2>/dev/null | sed 's/^/    /'

track="$DEMO_OUT/track/dataset.csv"
if [[ -f "$track" ]]; then
  echo "fit: tracked sample frames ($track)"
  mkdir -p "$out/track"
  if "$COR" fit "$track" --out "$out/track" --prior "$out/table.json" --bootstrap 200 > "$out/track/summary.txt" 2>"$out/track/errors.txt"; then
    grep -E "^cor fit|dropped|^  band|^Pairs|^       |^Overall" "$out/track/summary.txt" || true
    echo "  (pairs.csv there: per pair the prior law's residuals; bands without enough data kept from the prior)"
  else
    echo "  could not fit the tracked dataset: $(cat "$out/track/errors.txt")"
  fi
else
  echo "fit: no tracked dataset at $track (tracker stage not run): skipped"
fi
