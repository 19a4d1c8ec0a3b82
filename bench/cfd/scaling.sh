#!/usr/bin/env bash
# Cost of the CFD-DEM against the cell count, and its memory per cell and per particle, so a user can predict a
# run: the settled full B1 bed (bench/cfd/spouted_full.json, 44,800 beads, settled once and cached as in
# full_bed_speed.sh) restarted on the B1 box gridded coarser and finer than its 26 x 14 x 167 cells (the same
# particles, so the DEM's share stays and the gas and coupling's grow), each for a short coupled slice with the
# case's default settings. One more run on the B1 grid with only the lower half of the beads gives the memory per
# particle (difference of the peak resident sizes, /usr/bin/time). Prints a table and writes WORK/scaling.csv.
# A slice from the settled bed is the bed's start-up (the gas lifts the packed bed), as in full_bed_speed.sh.
#   bench/cfd/scaling.sh [COR_BINARY] [SLICE_S (0.01)] [WORK_DIR (out/bench/cfd_full)] [GRIDS ("13x7x84 20x11x128
#                        26x14x167 34x18x216")]
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
cor=${1:-$here/build/apps/cor/cor}
slice=${2:-0.01}
work=${3:-$here/out/bench/cfd_full}
grids=${4:-13x7x84 20x11x128 26x14x167 34x18x216}
mkdir -p "$work"
work=$(cd "$work" && pwd)
source "$here/bench/cfd/full_bed_common.sh"
ensure_settled "$cor" "$here" "$work"
echo "load average at start: $(cut -d' ' -f1-3 /proc/loadavg) ($(nproc) cores)"

# The lower half of the settled beads (by height): the same grid with half the particles.
half="$work/scaling/settled_lower_half.csv"
mkdir -p "$work/scaling"
python3 - "$work/settled/settled.csv" "$half" <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
rows.sort(key=lambda r: float(r["z_m"]))
with open(sys.argv[2] + ".tmp", "w", newline="") as f:
    w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
    w.writeheader()
    w.writerows(rows[: len(rows) // 2])
import os
os.replace(sys.argv[2] + ".tmp", sys.argv[2])
PY

results="$work/scaling/runs.txt"
: > "$results"
run_one() {  # run_one LABEL SETTLED_CSV CELLS_JSON
  local label=$1 settled=$2 cells=$3
  local dir="$work/scaling/$label"
  restart_case "$here" "$settled" "$dir.json" "coupling.duration_s=$slice" "coupling.average_from_s=0.0" \
    "grid.cells=$cells"
  /usr/bin/time -f "%M" -o "$dir.rss" "$cor" dem run "$dir.json" --out "$dir" --quiet
  echo "$label $dir $(cat "$dir.rss")" >> "$results"
  echo "  $label done ($(cut -d' ' -f1 /proc/loadavg) load)"
}
for g in $grids; do
  run_one "grid_$g" "$work/settled/settled.csv" "[${g//x/,}]"
done
run_one "half_particles_26x14x167" "$half" "[26,14,167]"
echo "load average at end: $(cut -d' ' -f1-3 /proc/loadavg)"

python3 - "$results" "$work/scaling.csv" <<'PY'
import csv, json, os, sys
runs = []
for line in open(sys.argv[1]):
    label, path, rss_kb = line.split()
    s = json.load(open(os.path.join(path, "summary.json")))
    cells = s["cells"][0] * s["cells"][1] * s["cells"][2]
    parts = s["wall_time_parts_s"]
    d = s["wall_time_coupled_s"] / s["wall_s_per_simulated_s"]  # simulated time (the last step may pass the slice's end)
    runs.append({"run": label, "particles": s["particles"], "cells": cells,
                 "cell_size_over_d": min(0.154 / s["cells"][0], 0.084 / s["cells"][1], 1.0 / s["cells"][2]) / 0.00404,
                 "gas_steps": s["gas_steps"], "wall_s_per_simulated_s": s["wall_s_per_simulated_s"],
                 "dem_s_per_s": parts["dem"] / d, "gas_s_per_s": parts["gas"] / d,
                 "coupling_s_per_s": (parts["forces"] + parts["deposit"]) / d,
                 "gas_and_coupling_ms_per_gas_step": 1e3 * (parts["gas"] + parts["forces"] + parts["deposit"]) / s["gas_steps"],
                 "peak_rss_MiB": int(rss_kb) / 1024})
full = [r for r in runs if r["run"].startswith("grid_")]
half = [r for r in runs if r["run"].startswith("half_")]
by_cells = sorted(full, key=lambda r: r["cells"])
print(f"{'cells':>8} {'h/d':>5} {'particles':>9} {'gas steps':>9} {'wall s/sim s':>12} {'DEM':>6} {'gas':>6} {'coupling':>8} "
      f"{'gas+coupling ms/gas step':>24} {'peak RSS MiB':>12}")
for r in by_cells + half:
    print(f"{r['cells']:>8} {r['cell_size_over_d']:>5.2f} {r['particles']:>9} {r['gas_steps']:>9} {r['wall_s_per_simulated_s']:>12.0f} "
          f"{r['dem_s_per_s']:>6.0f} {r['gas_s_per_s']:>6.0f} {r['coupling_s_per_s']:>8.0f} "
          f"{r['gas_and_coupling_ms_per_gas_step']:>24.2f} {r['peak_rss_MiB']:>12.1f}")
if len(by_cells) >= 2:
    a, b = by_cells[0], by_cells[-1]
    per_cell = (b["peak_rss_MiB"] - a["peak_rss_MiB"]) * 2**20 / (b["cells"] - a["cells"])
    cost = (b["gas_and_coupling_ms_per_gas_step"] - a["gas_and_coupling_ms_per_gas_step"]) / (b["cells"] - a["cells"])
    print(f"memory per cell: {per_cell:.0f} bytes ({a['cells']} -> {b['cells']} cells); gas and coupling: "
          f"{1e3 * cost:.3f} us per cell and gas step (the slope {a['cells']} -> {b['cells']} cells)")
b1 = [r for r in full if r["cells"] == 26 * 14 * 167]
if b1 and half:
    per_particle = (b1[0]["peak_rss_MiB"] - half[0]["peak_rss_MiB"]) * 2**20 / (b1[0]["particles"] - half[0]["particles"])
    print(f"memory per particle: {per_particle:.0f} bytes ({half[0]['particles']} -> {b1[0]['particles']} particles, "
          f"26 x 14 x 167 cells)")
with open(sys.argv[2] + ".tmp", "w", newline="") as f:
    w = csv.DictWriter(f, fieldnames=list(runs[0].keys()))
    w.writeheader()
    w.writerows(runs)
os.replace(sys.argv[2] + ".tmp", sys.argv[2])
print(f"written {sys.argv[2]}")
PY
