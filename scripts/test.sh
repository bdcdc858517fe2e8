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
  "$root/scripts/build.sh" "$root/build-asan" -DCELL_SANITIZE=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCELL_BENCH=OFF
  (cd "$root/build-asan" && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
     ctest --output-on-failure --timeout 900 -j2 -LE no_sanitize)
fi

if [ "${CELL_TSAN:-1}" != 0 ]; then
  # The TSan stage covers the Modbus server, clients, remote I/O, encoder poller and belt history
  # (plc_io), the server's socket loop under the fuzzer (test_fuzz_modbus_server_replay), the
  # records' writer thread with its store (test_records, test_event_store), and the frame loop's
  # threads on the wall clock (camera, processing, actuation, Modbus server, records:
  # test_e2e_realtime's smoke case, one short run with no CPU hog), and the Aravis camera with
  # Aravis's threads (test_aravis_fake_camera, test_aravis_camera; each enters its own network
  # namespace as everywhere). Aravis hands buffers over through GLib's queues, which TSan cannot
  # see: AravisCamera annotates that hand-off in TSan builds (aravis_camera.cpp, StreamHandOff).
  # CELL_TSAN=all runs every test to triage the rest.
  echo "== ThreadSanitizer build"
  tsan_tests="test_plc_io_(clock|server|clients|remote_io|belt_encoder|stress|field|belt_history)|test_records$|test_event_store"
  tsan_tests="$tsan_tests|test_fuzz_modbus_server_replay|test_e2e_realtime|test_aravis_(fake_)?camera$"
  cmake -S "$root" -B "$root/build-tsan" -DCELL_TSAN=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCELL_BENCH=OFF >/dev/null
  if [ "${CELL_TSAN:-1}" = all ]; then
    cmake --build "$root/build-tsan" -j"$(nproc)"
    tsan_tests="."
  else
    cmake --build "$root/build-tsan" -j"$(nproc)" --target test_plc_io_clock test_plc_io_server test_plc_io_clients \
      test_plc_io_remote_io test_plc_io_belt_encoder test_plc_io_stress test_plc_io_field test_plc_io_belt_history \
      test_records test_event_store fuzz_modbus_server_replay test_e2e_realtime test_aravis_fake_camera test_aravis_camera
  fi
  # halt_on_error: a data race fails its test, never only a line in the log.
  (cd "$root/build-tsan" && TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1 suppressions=$root/scripts/tsan.supp" \
     CELL_RT_MATRIX=smoke CELL_RT_HOG=0 \
     ctest --output-on-failure --timeout 900 -j2 -LE "no_sanitize|no_tsan" -R "$tsan_tests")
fi
