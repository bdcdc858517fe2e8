cell_add_test(test_calibration
  SOURCES board_renderer.cpp test_intrinsics.cpp test_belt_scale.cpp test_belt_motion.cpp
    test_reject_timing.cpp test_calibration_file.cpp
  LIBS calibration opencv_imgproc opencv_calib3d opencv_imgcodecs
  LABELS unit)
# GCC 12 reports false -Wrestrict on std::string concatenation at -O2 (GCC bug 105651).
target_compile_options(test_calibration PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>)

# Runs the real `cell` binary.
cell_add_test(test_calibrate_cli
  SOURCES test_calibrate_cli.cpp board_renderer.cpp
  LIBS calibration opencv_imgproc opencv_calib3d opencv_imgcodecs
  LABELS unit)
target_compile_definitions(test_calibrate_cli PRIVATE CELL_EXE="$<TARGET_FILE:cell>")
add_dependencies(test_calibrate_cli cell)
target_compile_options(test_calibrate_cli PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>)

# The calibration against the camera it is used with (the composition root's check).
cell_add_test(test_calibration_camera SOURCES test_camera_check.cpp LIBS calibration opencv_calib3d LABELS unit)
target_compile_options(test_calibration_camera PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>)
# The pan/tilt head's geometry and its calibration from board views rendered at known poses.
cell_add_test(test_head_calibration
  SOURCES board_renderer.cpp test_head_geometry.cpp
  LIBS calibration opencv_imgproc opencv_calib3d
  LABELS unit)
target_compile_options(test_head_calibration PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>)
