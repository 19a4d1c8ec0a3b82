#!/usr/bin/env bash
# The full spouted bed of Table 3.6 (bench/cfd/spouted_full.json) run once per restitution from the settled bed
# (settled once and cached, as in full_bed_speed.sh) and compared with `cor cfd compare`: B1 (60 m/s spout) or
# B2 (90 m/s). The thesis averages 2.5-7.5 s; at ~15 min (idle) to ~45 min (busy) of wall time per simulated
# second per run, the defaults here (1.2 s, averaged from 0.4 s) are the developing bed, not its quasi-steady state.
#   bench/cfd/full_bed_compare.sh [COR_BINARY] [SPOUT_MPS (60)] [DURATION_S (1.2)] [AVERAGE_FROM_S (0.4)]
#                                 [WORK_DIR (out/bench/cfd_full)] [RESTITUTIONS (constant:0.97,table)] [JOBS (2)]
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
cor=${1:-$here/build/apps/cor/cor}
spout=${2:-60}
duration=${3:-1.2}
average_from=${4:-0.4}
work=${5:-$here/out/bench/cfd_full}
restitutions=${6:-constant:0.97,table}
jobs=${7:-2}
mkdir -p "$work"
work=$(cd "$work" && pwd)
source "$here/bench/cfd/full_bed_common.sh"
ensure_settled "$cor" "$here" "$work"
name="spout${spout}_${duration}s"
# One DEM thread per run when two run at a time; the gas and coupling pick their threads themselves.
threads=$(( jobs > 1 ? 1 : 0 ))
restart_case "$here" "$work/settled/settled.csv" "$work/$name.json" "gas.spout.velocity_m_s=$spout" \
  "coupling.duration_s=$duration" "coupling.average_from_s=$average_from" "coupling.snapshot_every_s=0.2" \
  "dem.threads=$threads"
"$cor" cfd compare "$work/$name.json" --out "$work/$name" --restitutions "$restitutions" --jobs "$jobs"
