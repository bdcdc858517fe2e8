# Acquisition over loopback GigE Vision (Aravis's in-process fake camera), alone and with the cell's
# frame loop on the frames: prints one JSON object.
add_executable(bench_camera_acquisition bench_acquisition.cpp)
target_link_libraries(bench_camera_acquisition PRIVATE cell_camera_fake cell_line cell_sim recipes
  PkgConfig::ARAVIS nlohmann_json::nlohmann_json Threads::Threads)
target_compile_definitions(bench_camera_acquisition PRIVATE CELL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
cell_target_defaults(bench_camera_acquisition)
