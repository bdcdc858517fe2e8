#!/usr/bin/env bash
# The whole test suite: installs what is missing, builds the optimized tree and runs every test,
# then (unless CELL_SANITIZE=0) builds again under AddressSanitizer + UBSan and runs the tests there.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/setup.sh"

echo "== optimized build"
"$root/scripts/build.sh" "$root/build"
(cd "$root/build" && ctest --output-on-failure --timeout 600 -j2)

if [ "${CELL_SANITIZE:-1}" != 0 ]; then
  echo "== AddressSanitizer + UndefinedBehaviorSanitizer build"
  "$root/scripts/build.sh" "$root/build-asan" -DCELL_SANITIZE=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo
  (cd "$root/build-asan" && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
     ctest --output-on-failure --timeout 900 -j2 -LE no_sanitize)
fi
