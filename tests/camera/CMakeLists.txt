# Camera backends. The Aravis test runs against Aravis's own fake GigE Vision camera
# (arv-fake-gv-camera-0.8, Debian aravis-tools) inside a private network namespace that the test
# enters itself (unshare(CLONE_NEWNET), loopback only), because GigE discovery broadcasts on every
# interface; it needs root (or CAP_SYS_ADMIN) and says plainly when it skips.
cell_add_test(test_camera_units SOURCES test_camera_units.cpp LIBS cell_camera LABELS unit)
cell_add_test(test_video_capture_camera SOURCES test_video_capture_camera.cpp
  LIBS cell_camera opencv_imgcodecs opencv_videoio LABELS unit)
cell_add_test(test_aravis_camera SOURCES test_aravis_camera.cpp LIBS cell_camera LABELS integration)
# Without the privilege for a private network namespace the test prints "SKIPPED: <why>": CTest
# then reports it as skipped, not passed.
set_tests_properties(test_aravis_camera PROPERTIES SKIP_REGULAR_EXPRESSION "SKIPPED: " TIMEOUT 120)
