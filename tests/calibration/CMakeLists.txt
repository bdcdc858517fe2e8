cell_add_test(test_calibration
  SOURCES board_renderer.cpp test_intrinsics.cpp test_belt_scale.cpp test_belt_motion.cpp
    test_reject_timing.cpp test_calibration_file.cpp
  LIBS calibration opencv_imgproc opencv_calib3d opencv_imgcodecs
  LABELS unit)
# GCC 12 reports false -Wrestrict on std::string concatenation at -O2 (GCC bug 105651).
target_compile_options(test_calibration PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>)
