# calibration: camera intrinsics, pixel-to-mm and the belt frame, belt speed, reject latency;
# the calibration file format. Below cell/: includes nothing from it.
add_library(calibration
  src/calibration_file.cpp
  src/intrinsics.cpp
  src/belt_scale.cpp
  src/belt_motion.cpp
  src/reject_timing.cpp
  src/pixel_mapper.cpp
  src/camera_check.cpp
  src/head_geometry.cpp
  src/head_calibration.cpp
)
target_include_directories(calibration PUBLIC include)
target_link_libraries(calibration PUBLIC opencv_core opencv_imgproc opencv_calib3d safe_input)
cell_target_defaults(calibration)
# GCC 12 reports false -Wrestrict on std::string concatenation at -O2 (GCC bug 105651).
target_compile_options(calibration PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>)
