#!/usr/bin/env bash
# The main job on the bundled data_samples/: installs what is missing, builds, then runs each stage in
# scripts/demo.d/ in order (track sample frames -> fit -> coefficient table -> DEM free-fall check).
#   scripts/demo.sh [OUT_DIR]      (default: out/demo)
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$here/scripts/setup.sh" "$here/build"
export COR="$here/build/apps/cor/cor"
export COR_SOURCE="$here"
export DEMO_OUT=$(mkdir -p "${1:-$here/out/demo}" && cd "${1:-$here/out/demo}" && pwd)
status=0
for stage in "$here"/scripts/demo.d/*.sh; do
  name=$(basename "$stage" .sh)
  echo
  echo "=== $name ==="
  if ! bash "$stage"; then
    echo "stage $name FAILED" >&2
    status=1
  fi
done
echo
echo "All outputs are in $DEMO_OUT"
exit $status
