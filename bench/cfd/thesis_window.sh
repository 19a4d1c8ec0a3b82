#!/usr/bin/env bash
# The thesis's averaging window for the full spouted bed B1 (Table 3.6: bench/cfd/spouted_full.json, 60 m/s spout):
# 7.5 s coupled from the settled bed (settled once and cached, as in full_bed_speed.sh), averaged over 2.5-7.5 s
# (the thesis calls the first 2.5 s the developing period), at constant e = 0.97 and with the dynamic law
# (`table`: the coefficient table per material pair, glass-glass and glass-acrylic). The runs are those of
# `cor cfd compare` (one process per restitution; a finished run is reused when rerun with the same inputs).
# Hours of machine time: at 8 min of wall per simulated second a run is an hour.
#
# While it runs, prints every PROGRESS_S seconds each run's simulated time (from its snapshots, written every
# 0.25 s) and an estimate of the time left. At the end writes, in WORK/thesis_window_<DURATION>s/:
#   thesis_window.csv           per run: bed expansion, pressure drop mean and standard deviation (its
#                               fluctuation), dp over the bed weight, the energies, wall time (the window's means)
#   thesis_window_profiles.csv  per run, height (0.15 m and 0.25 m) and bin across the width: the time-mean
#                               vertical particle velocity (the thesis compares these with Link et al. 2008's PEPT)
#   comparison_profiles_z0.15m.png, comparison_profiles_z0.25m.png  the profiles of every run (cor cfd compare)
#   comparison.csv / comparison.md, and one folder per run (series.csv, profiles.csv, summary.json, snapshots)
#
#   bench/cfd/thesis_window.sh [COR_BINARY] [DURATION_S (7.5)] [AVERAGE_FROM_S (2.5)] [WORK_DIR (out/bench/cfd_full)]
#                              [RESTITUTIONS (constant:0.97,table)] [JOBS (1)] [PROGRESS_S (60)]
# JOBS 1 runs one restitution at a time with the DEM's automatic threads (the fastest per run on 2 cores); JOBS 2
# runs both at once with one DEM thread each.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
cor=${1:-$here/build/apps/cor/cor}
duration=${2:-7.5}
average_from=${3:-2.5}
work=${4:-$here/out/bench/cfd_full}
restitutions=${5:-constant:0.97,table}
jobs=${6:-1}
progress_s=${7:-60}
snapshot_every=0.25
mkdir -p "$work"
work=$(cd "$work" && pwd)
source "$here/bench/cfd/full_bed_common.sh"
ensure_settled "$cor" "$here" "$work"
name="thesis_window_${duration}s"
out="$work/$name"
threads=$(( jobs > 1 ? 1 : 0 ))
restart_case "$here" "$work/settled/settled.csv" "$work/$name.json" "gas.spout.velocity_m_s=60" \
  "coupling.duration_s=$duration" "coupling.average_from_s=$average_from" \
  "coupling.snapshot_every_s=$snapshot_every" "dem.threads=$threads"
echo "B1, $duration s coupled, averaged from $average_from s, restitutions $restitutions, $jobs at a time;" \
  "load average $(cut -d' ' -f1-3 /proc/loadavg) on $(nproc) cores; outputs in $out"

start=$(date +%s)
status=0
"$cor" cfd compare "$work/$name.json" --out "$out" --restitutions "$restitutions" --jobs "$jobs" --quiet &
compare=$!
# Progress from the snapshots each run has written so far (its index is rewritten after every snapshot).
report_progress() {
  python3 - "$out" "$restitutions" "$duration" "$snapshot_every" "$(( $(date +%s) - start ))" <<'PY'
import os, re, sys
out, specs, duration, every, elapsed = sys.argv[1], sys.argv[2].split(","), float(sys.argv[3]), float(sys.argv[4]), int(sys.argv[5])
parts = []
done_total = 0.0
for spec in specs:
    run = spec.replace(":", "_")
    index = os.path.join(out, run, "snapshots.xdmf")
    t = 0.0
    if os.path.exists(os.path.join(out, run, "summary.json")):
        t = duration
    elif os.path.exists(index):
        times = re.findall(r'<Time Value="([^"]+)"', open(index).read())
        t = max((float(x) for x in times), default=0.0)
    done_total += t
    parts.append(f"{spec} {t:.2f}/{duration:g} s")
left = ""
if done_total > 0:
    rate = elapsed / done_total
    left = f", ~{(len(specs) * duration - done_total) * rate / 60:.0f} min left at {rate / 60:.1f} min per simulated s"
print(f"[{elapsed // 60:.0f} min] " + ", ".join(parts) + left, flush=True)
PY
}
while kill -0 "$compare" 2>/dev/null; do
  for (( i = 0; i < progress_s && $(kill -0 "$compare" 2>/dev/null && echo 1 || echo 0); i++ )); do sleep 1; done
  kill -0 "$compare" 2>/dev/null && report_progress
done
wait "$compare" || status=$?
echo "cor cfd compare finished (exit $status) after $(( ($(date +%s) - start) / 60 )) min;" \
  "load average $(cut -d' ' -f1-3 /proc/loadavg)"

python3 - "$out" "$restitutions" <<'PY'
import csv, json, math, os, sys
out, specs = sys.argv[1], sys.argv[2].split(",")
def write_csv(path, fields, rows):
    with open(path + ".tmp", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    os.replace(path + ".tmp", path)
summaries, profiles = [], []
for spec in specs:
    run = spec.replace(":", "_")
    path = os.path.join(out, run, "summary.json")
    if not os.path.exists(path):
        summaries.append({"run": run, "restitution": spec, "status": "missing"})
        continue
    s = json.load(open(path))
    summaries.append({"run": run, "restitution": spec, "status": s.get("status"),
                      "average_from_s": s.get("average_from_s"), "duration_s": s.get("duration_s"),
                      "window_samples": s.get("window_samples"),
                      "bed_expansion_ratio": s.get("bed_expansion_ratio"), "dp_mean_Pa": s.get("dp_mean_Pa"),
                      "dp_std_Pa": s.get("dp_std_Pa"), "bed_weight_per_area_Pa": s.get("bed_weight_per_area_Pa"),
                      "dp_over_weight": s.get("dp_over_weight"), "ke_translational_J": s.get("ke_translational_J"),
                      "ke_rotational_J": s.get("ke_rotational_J"), "lost_particles": s.get("lost_particles"),
                      "wall_s_per_simulated_s": s.get("wall_s_per_simulated_s")})
    prof = os.path.join(out, run, "profiles.csv")
    if os.path.exists(prof):
        for r in csv.DictReader(open(prof)):
            profiles.append({"run": run, "restitution": spec, "height_m": r["height_m"], "x_m": r["x_m"],
                             "vz_mps": r["vy_mps"], "samples": r["samples"]})
fields = list(dict.fromkeys(k for s in summaries for k in s))
write_csv(os.path.join(out, "thesis_window.csv"), fields, summaries)
write_csv(os.path.join(out, "thesis_window_profiles.csv"),
          ["run", "restitution", "height_m", "x_m", "vz_mps", "samples"], profiles)
def fmt(v, spec):
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)
print(f"{'run':<16} {'status':<7} {'expansion':>9} {'dp mean Pa':>10} {'dp std Pa':>9} {'dp/W':>6} {'wall s/sim s':>12}")
for s in summaries:
    print(f"{s['run']:<16} {str(s['status']):<7} {fmt(s.get('bed_expansion_ratio'), '9.3f')} "
          f"{fmt(s.get('dp_mean_Pa'), '10.1f')} {fmt(s.get('dp_std_Pa'), '9.1f')} {fmt(s.get('dp_over_weight'), '6.3f')} "
          f"{fmt(s.get('wall_s_per_simulated_s'), '12.0f')}")
for h in sorted({p["height_m"] for p in profiles}, key=float):
    print(f"vertical particle velocity (m/s) across the width at {float(h):g} m (bins from x = 0):")
    for spec in specs:
        run = spec.replace(":", "_")
        row = [p for p in profiles if p["run"] == run and p["height_m"] == h]
        print(f"  {run:<16} " + " ".join(f"{float(p['vz_mps']):+.2f}" if p["vz_mps"] not in ("", "nan") else "  -  "
                                          for p in row))
print(f"written {os.path.join(out, 'thesis_window.csv')}, {os.path.join(out, 'thesis_window_profiles.csv')}; "
      f"plots {os.path.join(out, 'comparison_profiles_z*.png')}")
PY
exit "$status"
