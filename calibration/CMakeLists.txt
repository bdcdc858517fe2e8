# calibration: camera intrinsics, pixel-to-mm and the belt frame, belt speed, reject latency.
add_library(calibration INTERFACE)
target_include_directories(calibration INTERFACE include)
target_link_libraries(calibration INTERFACE ${OpenCV_LIBS})
