# The installation: the service's watchdog against a fake notify socket (this test plays systemd).
add_test(NAME test_service_watchdog COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_watchdog.py
         $<TARGET_FILE:cell> ${PROJECT_SOURCE_DIR})
set_tests_properties(test_service_watchdog PROPERTIES LABELS "e2e;no_sanitize" TIMEOUT 300)
