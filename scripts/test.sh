#!/usr/bin/env bash
# The whole test suite: installs what is missing, builds, runs CTest.
#   scripts/test.sh                 Release build in build/
#   scripts/test.sh --sanitize      ASan/UBSan build in build-asan/
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
if [[ ${1:-} == --sanitize ]]; then
  "$here/scripts/setup.sh" "$here/build-asan" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCOR_SANITIZE=ON
  build="$here/build-asan"
else
  "$here/scripts/setup.sh" "$here/build"
  build="$here/build"
fi
cd "$build"
ctest --output-on-failure -j "$(nproc 2>/dev/null || echo 2)"
