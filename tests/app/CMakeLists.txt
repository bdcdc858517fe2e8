# The running cell's field I/O: reject confirmation, the reject output and encoder chosen by
# configuration, encoder-based reject timing through belt stops and speed changes.
cell_add_test(test_app_reject_confirm SOURCES test_reject_confirm.cpp LIBS cell_app LABELS e2e)
cell_add_test(test_app_field_io_config SOURCES test_field_io_config.cpp LIBS cell_app LABELS integration)
set_tests_properties(test_app_field_io_config PROPERTIES TIMEOUT 120)
cell_add_test(test_app_encoder_speed_profile SOURCES test_encoder_speed_profile.cpp LIBS cell_app LABELS e2e)
cell_add_test(test_app_confirm_fault_plc SOURCES test_confirm_fault_plc.cpp LIBS cell_app LABELS integration)
set_tests_properties(test_app_confirm_fault_plc PROPERTIES TIMEOUT 120)
# The PLC's belt speed for a cell without an encoder (libmodbus client on loopback).
cell_add_test(test_app_plc_belt_speed SOURCES test_plc_belt_speed.cpp LIBS cell_app LABELS integration)
set_tests_properties(test_app_plc_belt_speed PROPERTIES TIMEOUT 120)
# The operator's control channel to a running cell (a Unix socket in a temp folder; no network),
# also while the cell lingers after a short simulated run.
cell_add_test(test_control_channel
  SOURCES test_control_channel.cpp ../recipes/recipe_fixture.cpp
  LIBS cell_app recipes opencv_imgcodecs opencv_imgproc
  LABELS unit)
target_include_directories(test_control_channel PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../recipes)
# GCC 12 reports false -Wrestrict on std::string assignment/concatenation at -O2 (GCC bug 105651).
target_compile_options(test_control_channel PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>)
# A part that leaves unjudged (frames too far apart to see it in the inspection zone) is aimed at by the
# caliper's leading edge.
cell_add_test(test_app_unjudged_aim SOURCES test_unjudged_aim.cpp LIBS cell_app LABELS e2e)
# A part the detector boxes in two pieces (a belt-coloured band across it) is one part, one verdict.
cell_add_test(test_app_part_fragments SOURCES test_part_fragments.cpp LIBS cell_app LABELS e2e)
# A can whose bare ends fade into the belt (no label), seen once or twice, is struck at its leading
# edge: the caliper looks past its short blob, and a view the image cuts is not judged.
cell_add_test(test_app_bare_end_aim SOURCES test_bare_end_aim.cpp LIBS cell_app LABELS e2e)
# A part that leaves unjudged between frames far apart is judged on its last view, in time for the arm.
cell_add_test(test_app_departure_in_time SOURCES test_departure_in_time.cpp LIBS cell_app LABELS e2e)
# The lowest --fps `cell run` accepts for a belt speed: every part seen whole once where it is inspected.
cell_add_test(test_app_frame_rate_floor SOURCES test_frame_rate_floor.cpp LIBS cell_app LABELS e2e)
# `cell run --cpu N`: the frame loop pinned to one CPU, unpinned again after the run.
cell_add_test(test_app_frame_loop_cpu SOURCES test_frame_loop_cpu.cpp LIBS cell_app LABELS integration)
# SIGTERM / SIGINT end `cell run` cleanly (the real binary, a coil wired to energise to pass on a
# libmodbus peer, the event store): rejects owed fired, the output de-energised, every verdict recorded.
cell_add_test(test_app_stop_signal SOURCES test_stop_signal.cpp LIBS cell_app LABELS integration)
add_dependencies(test_app_stop_signal cell)
set_tests_properties(test_app_stop_signal PROPERTIES TIMEOUT 300)
# The PLC's recipe changes: the library's index by number, the worker (newest wins, rate limit).
cell_add_test(test_recipe_changes
  SOURCES test_recipe_changes.cpp ../recipes/recipe_fixture.cpp
  LIBS cell_app recipes opencv_imgcodecs opencv_imgproc
  LABELS unit)
target_include_directories(test_recipe_changes PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../recipes)
target_compile_options(test_recipe_changes PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>)
# The line file: its docs table, a file of every kind, 30+ malformed files each with its own error,
# and `cell line check`'s output reading back to the same configuration; `cell run`'s PLC write
# options over the line file's, refused and taken by the executable itself.
cell_add_test(test_app_line_file SOURCES test_line_file.cpp LIBS cell_app LABELS unit)
target_compile_options(test_app_line_file PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>)
target_compile_definitions(test_app_line_file PRIVATE CELL_EXE="$<TARGET_FILE:cell>")
add_dependencies(test_app_line_file cell)
# The pan/tilt head in the running cell: the simulated head follows accepted gears downstream at 40
# and 400 mm/s (both laws), verdicts as without it; a head that stops answering is fault code 9 to a
# libmodbus client on loopback, and the cell keeps inspecting.
cell_add_test(test_app_head_follow SOURCES test_head_follow.cpp LIBS cell_app LABELS e2e)
set_tests_properties(test_app_head_follow PROPERTIES TIMEOUT 300)
# The frame watchdog driven by hand as the two real-time threads drive it: a failed grab judged when
# it returned, frames dropped between two no silence.
cell_add_test(test_loop_camera_silence SOURCES test_loop_camera_silence.cpp LIBS cell_app LABELS unit)
# `cell run --record` with the simulated head: the follow's trace against the run's head table, the
# head camera's recorded view, the error's picture; a malformed trace named by file and line.
cell_add_test(test_app_head_recording SOURCES test_head_recording.cpp LIBS cell_app LABELS e2e)
