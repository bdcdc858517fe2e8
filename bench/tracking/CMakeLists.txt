# bench_aim: the aim controller's update cost per frame (each law) and one aim alone. JSON.
add_executable(bench_aim bench_aim.cpp)
target_link_libraries(bench_aim PRIVATE cell_tracking nlohmann_json::nlohmann_json opencv_calib3d)
cell_target_defaults(bench_aim)
