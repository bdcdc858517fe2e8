# The installation: the service's watchdog against a fake notify socket (this test plays systemd).
add_test(NAME test_service_watchdog COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_watchdog.py
         $<TARGET_FILE:cell> ${PROJECT_SOURCE_DIR})
set_tests_properties(test_service_watchdog PROPERTIES LABELS "e2e;no_sanitize" TIMEOUT 300)

# The .deb on a fresh Debian 12 root, installed with apt and booted under systemd-nspawn
# (docs/install.md). Opt-in, CELL_FRESH_ROOT=1: minutes, root and network to Debian's mirror;
# otherwise it prints that it was not asked for and exits 77 (skipped). It packages the tree it
# runs in, so it needs the cell built; no_sanitize: a sanitizer build's package is not what ships
# (its runtime is no dependency of the .deb).
add_test(NAME test_fresh_root COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_fresh_root.py
         ${PROJECT_BINARY_DIR})
set_tests_properties(test_fresh_root PROPERTIES LABELS "fresh_root;install;no_sanitize" TIMEOUT 1800
                     SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)
