# Shared by full_bed_speed.sh and full_bed_compare.sh (sourced): the settled full bed and cases restarted from it.

# ensure_settled COR HERE WORK: settles the 44,800 beads of bench/cfd/spouted_full.json once without gas (0.5 s
# of DEM time; cached in WORK/settled, never committed).
ensure_settled() {
  local cor=$1 here=$2 work=$3
  [[ -f "$work/settled/settled.csv" ]] && return 0
  echo "settling 44,800 beads (once; cached in $work/settled)"
  # The settling run with a token coupled time: run_cfd_case writes settled.csv before the gas starts.
  python3 - "$here/bench/cfd/spouted_full.json" "$work/settle_case.json" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
j["coupling"]["duration_s"] = 1e-5
j["dem"]["particles"][0]["insert"] = "lattice"
json.dump(j, open(sys.argv[2], "w"), indent=2)
PY
  cp "$here/bench/cfd/spouted_full.json" "$work/spouted_full.json"
  local t0
  t0=$(date +%s.%N)
  "$cor" dem run "$work/settle_case.json" --out "$work/settled" --quiet
  echo "settling took $(python3 -c "print(round($(date +%s.%N) - $t0, 1))") s wall"
}

# restart_case HERE SETTLED_CSV OUT_JSON [SECTION.KEY=JSON_VALUE ...]: spouted_full.json filled from the settled
# bed, with the given overrides (an empty value leaves the case's own).
restart_case() {
  local here=$1 settled=$2 out=$3
  shift 3
  python3 - "$here/bench/cfd/spouted_full.json" "$settled" "$out" "$@" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
group = j["dem"]["particles"][0]
for key in ("spacing_m", "region_lo", "region_hi", "perturbation"):
    group.pop(key, None)
group["insert"] = "file"
group["path"] = sys.argv[2]
j["dem"]["time"]["duration_s"] = 1e-5
for item in sys.argv[4:]:
    path, value = item.split("=", 1)
    if value == "":
        continue
    *parents, key = path.split(".")
    node = j
    for p in parents:
        node = node[p]
    node[key] = json.loads(value)
json.dump(j, open(sys.argv[3], "w"), indent=2)
PY
}
