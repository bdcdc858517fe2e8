# The web HMI in a real browser (Debian's chromium, driven by playwright-core from npm: `npm ci` in
# this folder, which scripts/setup.sh runs) against the simulated line in real time. Screenshots
# of each page are kept in the build tree (tests/hmi/artifacts).
find_program(NODE node REQUIRED)
add_test(NAME test_hmi_browser
  COMMAND ${NODE} ${CMAKE_CURRENT_SOURCE_DIR}/test_hmi_browser.mjs $<TARGET_FILE:cell> ${PROJECT_SOURCE_DIR}
          ${CMAKE_CURRENT_BINARY_DIR}/artifacts
  WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
# Real time on shared cores, and a browser: not under the sanitizers (the unit tests are).
set_tests_properties(test_hmi_browser PROPERTIES LABELS "e2e;integration;no_sanitize" TIMEOUT 240)

# The HMI's parts without a browser: tokens, the live feed, /metrics, the records view, shifts.
cell_add_test(test_hmi_units SOURCES test_hmi_units.cpp LIBS cell_app LABELS unit)
