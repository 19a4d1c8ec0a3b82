#!/usr/bin/env bash
# Does a longer gas step change the full B1 bed? Runs the settled bed (bench/cfd/spouted_full.json, settled once
# and cached as in full_bed_speed.sh) for DURATION_S coupled twice, side by side: the reference gas step
# (REF_COURANT, at most REF_STEPS DEM steps per gas step) and the candidate (COURANT, STEPS), and compares their
# series (every gas step): bed expansion, 95th-percentile top, pressure drop over the bed weight and the
# translational energy, as time means over the slice and as the largest difference at a common time. The first
# ~0.1 s from the settled bed is the start-up lift, a deterministic transient before the bed's chaos makes two
# runs drift apart, so it is the part where a time-step error would show as a systematic difference.
#   bench/cfd/gas_step_size_check.sh [COR_BINARY] [DURATION_S (0.1)] [COURANT (6)] [STEPS (40)] [REF_COURANT (3)]
#                                    [REF_STEPS (20)] [WORK_DIR (out/bench/cfd_full)]
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
cor=${1:-$here/build/apps/cor/cor}
duration=${2:-0.1}
courant=${3:-6}
steps=${4:-40}
ref_courant=${5:-3}
ref_steps=${6:-20}
work=${7:-$here/out/bench/cfd_full}
mkdir -p "$work"
work=$(cd "$work" && pwd)
source "$here/bench/cfd/full_bed_common.sh"
ensure_settled "$cor" "$here" "$work"
echo "load average at start: $(cut -d' ' -f1-3 /proc/loadavg) ($(nproc) cores)"
dirs=()
for pair in "$ref_courant:$ref_steps" "$courant:$steps"; do
  c=${pair%%:*} n=${pair##*:}
  name="step_check_${duration}s_cfl${c}_n${n}"
  # One DEM thread each: the two runs share the two cores.
  restart_case "$here" "$work/settled/settled.csv" "$work/$name.json" "coupling.duration_s=$duration" \
    "coupling.average_from_s=0.0" "coupling.series_every=1" "gas.max_courant=$c" \
    "coupling.dem_steps_per_gas_step=$n" "dem.threads=1"
  "$cor" dem run "$work/$name.json" --out "$work/$name" --quiet &
  dirs+=("$work/$name")
done
wait
echo "load average at end: $(cut -d' ' -f1-3 /proc/loadavg)"
python3 - "${dirs[@]}" <<'PY'
import bisect, csv, json, sys
def load(d):
    rows = list(csv.DictReader(open(d + "/series.csv")))
    return {k: [float(r[k]) for r in rows] for k in ("time_s", "expansion_ratio", "top_height_m", "dp_over_weight",
                                                   "ke_translational_J", "dem_steps_per_gas_step")}, json.load(open(d + "/summary.json"))
(ref, sref), (cand, scand) = load(sys.argv[1]), load(sys.argv[2])
def at(series, key, t):  # linear interpolation in time
    ts = series["time_s"]
    i = min(max(bisect.bisect_left(ts, t), 1), len(ts) - 1)
    w = (t - ts[i - 1]) / (ts[i] - ts[i - 1]) if ts[i] > ts[i - 1] else 0
    return series[key][i - 1] + w * (series[key][i] - series[key][i - 1])
for label, s, summ in (("reference", ref, sref), ("candidate", cand, scand)):
    print(f"{label}: max Courant {summ['max_courant']:g}, {summ['gas_steps']} gas steps, DEM steps per gas step "
          f"{min(s['dem_steps_per_gas_step'][1:]):.0f}-{max(s['dem_steps_per_gas_step'][1:]):.0f} "
          f"(mean {sum(s['dem_steps_per_gas_step'][1:]) / max(len(s['time_s']) - 1, 1):.1f}), "
          f"{summ['wall_time_coupled_s']:.0f} s wall")
# The first millisecond is the spout's impulsive start from rest (dp over W spikes to 10-25 in the first gas
# step, whose size differs): shown on its own, the comparison is over the rest.
start = 1e-3
for label, s in (("reference", ref), ("candidate", cand)):
    early = [x for t, x in zip(s["time_s"], s["dp_over_weight"]) if t < start]
    print(f"{label}: largest dp/W in the first {start * 1e3:g} ms {max(early):.1f}")
times = [t for t in ref["time_s"] if start <= t <= cand["time_s"][-1]]
print(f"{'quantity':<20} {'reference mean':>15} {'candidate mean':>15} {'mean diff':>10} {'largest diff':>12}")
for key in ("expansion_ratio", "top_height_m", "dp_over_weight", "ke_translational_J"):
    a = [at(ref, key, t) for t in times]
    b = [at(cand, key, t) for t in times]
    ma, mb = sum(a) / len(a), sum(b) / len(b)
    largest = max(abs(x - y) for x, y in zip(a, b))
    print(f"{key:<20} {ma:>15.5g} {mb:>15.5g} {(mb - ma) / abs(ma):>+9.2%} {largest / abs(ma):>11.2%}")
print(f"(from {start * 1e3:g} ms on; differences relative to the reference's mean; largest over the reference's sample "
      "times, candidate interpolated)")
PY
