#!/usr/bin/env bash
# Speed of the full spouted bed of Table 3.6, case B1 (bench/cfd/spouted_full.json: 44,800 beads, 26 x 14 x 167
# cells, 60 m/s spout): settles the bed once (cached in WORK/settled, ~0.5 s of DEM time; the settled bed is
# generated here, never committed), then runs a short coupled slice from it and prints the wall time per
# simulated second (issue 16: <= 8 min = 480 s on the idle machine), gas steps, DEM steps per gas step and pressure
# iterations.
# With TOLERANCE the pressure solve's relative tolerance (gas.pressure_tolerance, default the case's 1e-10)
# changes; the largest cell mass imbalance over the inflow (continuity_residual) is printed to judge it.
# With DEM_THREADS the DEM's thread count (dem.threads, default the case's 0: all cores) changes.
# With CONVECTION (explicit or implicit: the gas predictor, default the case's) and MAX_COURANT the gas step's
# scheme and its Courant limit change; with DEM_STEPS_MAX the most DEM steps per gas step
# (coupling.dem_steps_per_gas_step, adaptive below it).
#   bench/cfd/full_bed_speed.sh [COR_BINARY] [SLICE_S (default 0.01)] [WORK_DIR (default out/bench/cfd_full)]
#                               [TOLERANCE] [DEM_THREADS] [CONVECTION] [MAX_COURANT] [DEM_STEPS_MAX]
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
cor=${1:-$here/build/apps/cor/cor}
slice=${2:-0.01}
work=${3:-$here/out/bench/cfd_full}
tolerance=${4:-}
dem_threads=${5:-}
convection=${6:-}
max_courant=${7:-}
dem_steps_max=${8:-}
mkdir -p "$work"
work=$(cd "$work" && pwd)  # absolute: the slice case names the settled bed by path

source "$here/bench/cfd/full_bed_common.sh"
ensure_settled "$cor" "$here" "$work"
quoted() { if [[ -n "$1" ]]; then printf '"%s"' "$1"; fi; }  # a JSON string, or nothing (the case's own)
restart_case "$here" "$work/settled/settled.csv" "$work/slice_case.json" "coupling.duration_s=$slice" \
  "coupling.average_from_s=0.0" "coupling.series_every=1" "gas.pressure_tolerance=$tolerance" \
  "dem.threads=$dem_threads" "gas.convection=$(quoted "$convection")" "gas.max_courant=$max_courant" \
  "coupling.dem_steps_per_gas_step=$dem_steps_max"
slice_dir="$work/slice${tolerance:+_tol$tolerance}${dem_threads:+_threads$dem_threads}${convection:+_$convection}${max_courant:+_cfl$max_courant}${dem_steps_max:+_n$dem_steps_max}"
echo "load average before the slice: $(cut -d' ' -f1-3 /proc/loadavg) ($(nproc) cores)"
# The whole process's CPU time and peak memory besides the wall time: on a shared machine the wall time
# stretches with the other jobs' load (the CPU time much less, though spinning barriers add to it).
/usr/bin/time -f "%e %U %S %M" -o "$slice_dir.time" "$cor" dem run "$work/slice_case.json" --out "$slice_dir" --quiet
echo "load average after the slice: $(cut -d' ' -f1-3 /proc/loadavg)"
python3 - "$slice_dir/summary.json" "$slice_dir/series.csv" "$work/slice_case.json" "$slice_dir.time" <<'EOF'
import csv, json, sys
s = json.load(open(sys.argv[1]))
rows = list(csv.DictReader(line for line in open(sys.argv[2]) if not line.startswith("#")))
iters = [int(r["pressure_iterations"]) for r in rows[1:]]
sweeps = [int(r["momentum_sweeps"]) for r in rows[1:]]
ratio = [int(r["dem_steps_per_gas_step"]) for r in rows[1:]]
imbalance = max(float(r["continuity_residual"]) for r in rows[1:])
per_s = s["wall_s_per_simulated_s"]
print(f"full spouted bed B1: {s['particles']} particles, {s['cells'][0]} x {s['cells'][1]} x {s['cells'][2]} cells, "
      f"{s['duration_s']} s coupled in {s['gas_steps']} gas steps ({s['wall_time_coupled_s']:.1f} s wall)")
print(f"  DEM steps per gas step {min(ratio)}-{max(ratio)}, pressure iterations per step mean "
      f"{sum(iters) / max(len(iters), 1):.0f}, {s['wall_time_coupled_s'] / max(s['gas_steps'], 1):.3f} s wall per gas step")
print(f"  pressure tolerance {s['pressure_tolerance']:g}: worst cell mass imbalance {imbalance:.2e} of the inflow")
print(f"  gas predictor {s['convection']}, max Courant {s['max_courant']:g}, momentum sweeps per step mean "
      f"{sum(sweeps) / max(len(sweeps), 1):.1f}")
print(f"  DEM threads {json.load(open(sys.argv[3]))['dem']['threads']} (0: all cores)")
parts = s.get("wall_time_parts_s", {})
if parts:
    wall = s["wall_time_coupled_s"]
    simulated = wall / per_s  # the last gas step may pass the slice's end
    named = ("dem", "gas", "forces", "deposit")
    rest = wall - sum(parts[k] for k in named)
    print("  where the coupled wall time goes (s per simulated s, share): " + ", ".join(
        f"{k} {parts[k] / simulated:.0f} ({parts[k] / wall:.0%})" for k in named) +
        f", other (sampling, series, snapshots) {rest / simulated:.0f} ({rest / wall:.0%})")
    print(f"  of the gas step: predictor {parts['gas_predictor'] / simulated:.0f}, pressure solve "
          f"{parts['gas_pressure'] / simulated:.0f} s per simulated s")
elapsed, user, system, rss_kb = open(sys.argv[4]).read().split()[-4:]
print(f"  whole process: {float(elapsed):.1f} s wall, {float(user) + float(system):.1f} s CPU, peak memory "
      f"{int(rss_kb) / 1024:.0f} MiB")
print(f"  wall time per simulated second: {per_s:.0f} s = {per_s / 60:.1f} min (target <= 8 min)")
EOF
