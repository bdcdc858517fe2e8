#!/usr/bin/env bash
# The whole test suite: installs what is missing, builds the optimized tree and runs every test,
# then (unless CELL_SANITIZE=0) builds again under AddressSanitizer + UBSan and runs the tests there,
# then (unless CELL_TSAN=0) under ThreadSanitizer. Tests labelled no_sanitize are too slow or
# meaningless under any sanitizer; no_tsan ones only under TSan (each says why in its CMakeLists).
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

if [ "${CELL_TSAN:-1}" != 0 ]; then
  # For now the TSan stage covers the Modbus server, clients, remote I/O, encoder poller and belt
  # history (plc_io), and the records' writer thread with its store (test_records,
  # test_event_store): our own threads and locks, with no uninstrumented library threads, all clean.
  # The other tests still report races and lock-order inversions inside libraries built without
  # TSan (Aravis's GLib buffer hand-off, GDAL's mutexes under OpenCV's imgcodecs) that the
  # suppressions do not yet cover; CELL_TSAN=all runs every test to triage them.
  echo "== ThreadSanitizer build"
  tsan_tests="test_plc_io_(clock|server|clients|remote_io|belt_encoder|stress|field|belt_history)|test_records$|test_event_store"
  cmake -S "$root" -B "$root/build-tsan" -DCELL_TSAN=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
  if [ "${CELL_TSAN:-1}" = all ]; then
    cmake --build "$root/build-tsan" -j"$(nproc)"
    tsan_tests="."
  else
    cmake --build "$root/build-tsan" -j"$(nproc)" --target test_plc_io_clock test_plc_io_server test_plc_io_clients \
      test_plc_io_remote_io test_plc_io_belt_encoder test_plc_io_stress test_plc_io_field test_plc_io_belt_history \
      test_records test_event_store
  fi
  # halt_on_error: a data race fails its test, never only a line in the log.
  (cd "$root/build-tsan" && TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1 suppressions=$root/scripts/tsan.supp" \
     ctest --output-on-failure --timeout 900 -j2 -LE "no_sanitize|no_tsan" -R "$tsan_tests")
fi
