#!/usr/bin/env bash
# Peer benchmark: ../shared/bench/peers/liggghts_settle.in (7840 spheres settling, 40,000 steps) run by our
# DEM (data_samples/dem/peer_settle.json, the same initial positions bit for bit) beside LIGGGHTS and
# LAMMPS on 1 and 2 processes. Times are whole-process wall times (start to exit); the peers' own "Loop
# time" is printed too. Prints the final mean heights and the ratio of the faster peer's time to ours.
#   bench/dem/peer_settle.sh [COR_BINARY] [PEERS_DIR]
#   BUSY_CORE=1 bench/dem/peer_settle.sh ...   the same while one other process (`yes`) keeps a core busy
# Needs: apt-get install -y liggghts lammps openmpi-bin. The machine should be otherwise idle: on a
# loaded 2-core machine every barrier of a 2-thread/2-process run waits for a descheduled partner.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
cor=${1:-$here/build/apps/cor/cor}
peers=${2:-$here/../shared/bench/peers}
work=$(mktemp -d)
busy_pid=
cleanup() {
  if [[ -n $busy_pid ]]; then kill "$busy_pid" 2>/dev/null || true; fi
  rm -rf "$work"
}
trap cleanup EXIT
if [[ ${BUSY_CORE:-0} == 1 ]]; then
  yes > /dev/null &
  busy_pid=$!
  echo "one core kept busy by yes (pid $busy_pid)"
fi
echo "load average at start: $(cut -d' ' -f1-3 /proc/loadavg)"
mpirun_cmd=(mpirun --allow-run-as-root --oversubscribe -np 2)

now() { date +%s.%N; }
elapsed() { python3 -c "print(f'{$2 - $1:.2f}')"; }
# The thermo line of step 40000; column $2 (1-based) is the mean z.
peer_mean_z() { awk -v col="$2" '$1 == "40000" && NF >= col { z = $col } END { print z }' "$1"; }
peer_loop_time() { awk '/^Loop time/ { print $4 }' "$1" | tail -1; }

declare -A seconds mean_z loop split
run_peer() {  # name, column of c_zavg, command...
  local name=$1 col=$2; shift 2
  local dir="$work/$name"; mkdir -p "$dir"
  local t0; t0=$(now)
  (cd "$dir" && "$@" > out.log 2>&1)
  seconds[$name]=$(elapsed "$t0" "$(now)")
  mean_z[$name]=$(peer_mean_z "$dir/out.log" "$col")
  loop[$name]=$(peer_loop_time "$dir/out.log")
}
run_ours() {  # name, threads (0: the default, auto)
  local dir="$work/$1"; local t0; t0=$(now)
  "$cor" dem run "$here/data_samples/dem/peer_settle.json" --quiet --threads "$2" --out "$dir"
  seconds[$1]=$(elapsed "$t0" "$(now)")
  mean_z[$1]=$(python3 -c "import json; print(json.load(open('$dir/summary.json'))['final_mean_z_m'])")
  loop[$1]=$(python3 -c "import json; print(round(json.load(open('$dir/summary.json'))['wall_s'], 2))")
  split[$1]=$(python3 -c "import json; s = json.load(open('$dir/summary.json')).get('steps_by_threads', {}); print(s.get('one', '?'), 'steps on one thread,', s.get('all', '?'), 'on all')")
}

run_ours ours_auto 0
run_ours ours_2threads 2
run_ours ours_1thread 1
run_peer liggghts_1 6 liggghts -in "$peers/liggghts_settle.in"
run_peer liggghts_2 6 "${mpirun_cmd[@]}" liggghts -in "$peers/liggghts_settle.in"
run_peer lammps_1 7 lmp -in "$peers/lammps_settle.in"
run_peer lammps_2 7 "${mpirun_cmd[@]}" lmp -in "$peers/lammps_settle.in"

echo "load average at the end: $(cut -d' ' -f1-3 /proc/loadavg)"
printf '%-16s %10s %10s %14s\n' run wall_s loop_s final_mean_z_m
for name in ours_auto ours_2threads ours_1thread liggghts_1 liggghts_2 lammps_1 lammps_2; do
  printf '%-16s %10s %10s %14s\n' "$name" "${seconds[$name]}" "${loop[$name]:-?}" "${mean_z[$name]:-?}"
done
echo "ours_auto: ${split[ours_auto]}"
python3 - "${seconds[ours_auto]}" "${seconds[liggghts_1]}" "${seconds[liggghts_2]}" \
  "${seconds[lammps_1]}" "${seconds[lammps_2]}" "${mean_z[ours_auto]}" "${mean_z[liggghts_1]}" \
  "${mean_z[lammps_1]}" <<'PY'
import sys
ours, lg1, lg2, lm1, lm2 = map(float, sys.argv[1:6])
z_ours, z_lg, z_lm = (float(v) if v not in ("", "?") else float("nan") for v in sys.argv[6:9])
fastest_liggghts = min(lg1, lg2)
print(f"speed-up over the faster LIGGGHTS run: {fastest_liggghts / ours:.2f}x (target >= 2.5x); "
      f"over the faster LAMMPS run: {min(lm1, lm2) / ours:.2f}x")
print(f"final mean height: ours {z_ours:.5f} m, LIGGGHTS {z_lg:.5f} m ({100 * (z_ours / z_lg - 1):+.2f}%), "
      f"LAMMPS {z_lm:.5f} m ({100 * (z_ours / z_lm - 1):+.2f}%) (target within 1%)")
PY
