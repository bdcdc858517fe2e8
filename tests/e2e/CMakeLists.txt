cell_add_test(test_e2e_sim_line SOURCES test_sim_line.cpp LIBS cell_app LABELS e2e)

# The PLC's view of the running cell through pymodbus and mbpoll (loopback, bounded in time).
add_test(NAME test_plc_sim_line COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_plc_sim_line.py
         $<TARGET_FILE:cell> WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
# Real-time timing on 2 shared cores: not run under the sanitizers (the server itself is, by the
# plc_io tests).
set_tests_properties(test_plc_sim_line PROPERTIES LABELS "integration;e2e;no_sanitize" TIMEOUT 180)
cell_add_test(test_inspect_all SOURCES test_inspect_all.cpp LIBS cell_app LABELS e2e)

# The operator switches the running cell's recipe over its control socket (two 120-can runs in
# virtual time; a minute optimised, far longer under the sanitizers, which the unit tests cover).
add_test(NAME test_recipe_switch COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_recipe_switch.py
         $<TARGET_FILE:cell> WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(test_recipe_switch PROPERTIES LABELS "e2e;no_sanitize" TIMEOUT 600)

# The loop on the wall clock, both products at 40, 400 and 2000 mm/s, alone and beside a CPU hog:
# every miss comes with a timing fault. Alone on the machine (RUN_SERIAL): other tests would be a
# load of their own. CELL_RT_MATRIX=long for the issue's 200-part, 5-seed matrix.
cell_add_test(test_e2e_realtime SOURCES test_realtime.cpp LIBS cell_app LABELS e2e)
set_tests_properties(test_e2e_realtime PROPERTIES RUN_SERIAL TRUE TIMEOUT 600)

# The fault-injection matrix: one fault at a time through the composition root, a libmodbus PLC on
# loopback reading the map after every frame (docs/modbus-register-map.md has its table).
cell_add_test(test_fault_matrix SOURCES test_fault_matrix.cpp LIBS cell_app PkgConfig::MODBUS LABELS e2e integration)
set_tests_properties(test_fault_matrix PROPERTIES TIMEOUT 600)
# Footage as a camera through `cell`: a recorded simulated run replayed with the same verdicts, and
# footage drawn by the test (not the simulator), taught with `cell teach`, judged as its truth says.
cell_add_test(test_e2e_footage SOURCES test_footage.cpp LIBS cell_camera cell_line opencv_imgcodecs opencv_imgproc
  nlohmann_json::nlohmann_json LABELS e2e)
target_compile_definitions(test_e2e_footage PRIVATE CELL_EXE="$<TARGET_FILE:cell>")
add_dependencies(test_e2e_footage cell)
# From the repository, as a user runs it: `cell run` finds config/sim-line.yaml and the shipped recipes.
set_tests_properties(test_e2e_footage PROPERTIES TIMEOUT 600 WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
# GCC 12 reports false -Wrestrict on std::string concatenation at -O2 (GCC bug 105651).
target_compile_options(test_e2e_footage PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>)
# The records survive SIGKILL: the simulated line killed at random moments and restarted on the same
# database; every published verdict recorded exactly once, counters equal to the records, integrity
# ok. 12 kills here (about a minute); CELL_RECORDS_CRASH=long for the issue's 120. The unit tests
# cover the records under the sanitizers.
add_test(NAME test_records_crash COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_records_crash.py
         $<TARGET_FILE:cell> WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(test_records_crash PROPERTIES LABELS "e2e;no_sanitize" TIMEOUT 1200)
# The reject aim on many seeds (virtual time): 200 parts of each product at 40 and 2000 mm/s, the
# worst strike of each seed under 1 mm. 2 seeds of 30 parts here; CELL_AIM=long for the issue's 100 of 200.
# Not under the sanitizers: it runs test_e2e_sim_line's code for 240 parts, which they cover.
cell_add_test(test_e2e_reject_aim SOURCES test_reject_aim.cpp LIBS cell_app LABELS e2e no_sanitize)
if(TEST test_e2e_reject_aim)
  set_tests_properties(test_e2e_reject_aim PROPERTIES TIMEOUT 600)
endif()
