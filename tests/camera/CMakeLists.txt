# Camera layer tests.
#
# Unit (no network): conversions, factory, footage, recording and replay, reconnection logic,
# the simulator camera's faults.
cell_add_test(test_camera_units SOURCES test_camera_units.cpp LIBS cell_camera LABELS unit)
cell_add_test(test_pixel_format SOURCES test_pixel_format.cpp LIBS cell_camera LABELS unit)
cell_add_test(test_file_camera SOURCES test_file_camera.cpp
  LIBS cell_camera opencv_imgcodecs opencv_videoio LABELS unit)
cell_add_test(test_reconnecting_camera SOURCES test_reconnecting_camera.cpp LIBS cell_camera LABELS unit)
cell_add_test(test_sim_camera_faults SOURCES test_sim_camera_faults.cpp LIBS cell_sim LABELS unit)

# Integration against the real Aravis stack, each test process in its own network namespace with
# only loopback up (GigE discovery broadcasts on every interface): the process enters it itself
# (unshare(CLONE_NEWNET)) before any thread starts and refuses to run Aravis outside one. That
# needs root or CAP_SYS_ADMIN; without it the test prints "SKIPPED: " and CTest reports a skip.
#   test_aravis_fake_camera: Aravis's ArvGvFakeCamera served in the test process, frames drawn by
#     the test (pixel formats, triggers, corrupt frames, statistics, device listing).
#   test_aravis_camera: arv-fake-gv-camera-0.8 (Debian aravis-tools) as a separate process, killed
#     and restarted (watchdog, control-lost, reconnection).
cell_add_test(test_aravis_fake_camera SOURCES test_aravis_fake_camera.cpp
  LIBS cell_camera_fake PkgConfig::ARAVIS LABELS integration)
cell_add_test(test_aravis_camera SOURCES test_aravis_camera.cpp LIBS cell_camera_fake LABELS integration)
set_tests_properties(test_aravis_fake_camera test_aravis_camera PROPERTIES
  SKIP_REGULAR_EXPRESSION "SKIPPED: " TIMEOUT 180)

# Hardware: a V4L2 device. Runs where /dev/video* exists (CELL_V4L2_DEVICE picks one), exits 77
# saying it skipped elsewhere.
cell_add_test(test_v4l2_camera_hw SOURCES test_v4l2_camera_hw.cpp LIBS cell_camera LABELS hardware)
set_tests_properties(test_v4l2_camera_hw PROPERTIES SKIP_RETURN_CODE 77)

# The camera's faults in the loop (no network but loopback Modbus): the simulator's camera falls
# silent, drops frames or sends incomplete ones during a simulated run; the PLC's map (libmodbus on
# loopback) shows the safe state, the fault codes and their counts.
cell_add_test(test_camera_faults_loop SOURCES test_camera_faults_loop.cpp LIBS cell_app LABELS e2e)
set_tests_properties(test_camera_faults_loop PROPERTIES TIMEOUT 300)

# The simulated line over GigE Vision: the in-process fake camera draws the simulator's frames, the
# composition root opens it as camera kind aravis; its verdicts equal those of the simulator's own
# camera on the wall clock. In a private network namespace, like every Aravis test.
cell_add_test(test_gige_sim_line SOURCES test_gige_sim_line.cpp LIBS cell_app cell_camera_fake LABELS integration)
set_tests_properties(test_gige_sim_line PROPERTIES SKIP_REGULAR_EXPRESSION "SKIPPED: " TIMEOUT 300)

# `cell run` with an Aravis camera (arv-fake-gv-camera-0.8 as a separate process) absent at the start,
# then killed and restarted twice; the PLC (libmodbus) sees the safe state and fault code 4, and the
# cell comes back by itself. Prints the loss-to-safe-state and return times. About a minute.
cell_add_test(test_cell_run_camera_loss SOURCES test_cell_run_camera_loss.cpp LIBS cell_app cell_camera_fake LABELS integration)
add_dependencies(test_cell_run_camera_loss cell)
set_tests_properties(test_cell_run_camera_loss PROPERTIES SKIP_REGULAR_EXPRESSION "SKIPPED: " TIMEOUT 300)

# The shipped line file of a real line with an Aravis camera loads (README, "On a real line").
cell_add_test(test_aravis_line_example SOURCES test_aravis_line_example.cpp LIBS cell_app LABELS unit)
