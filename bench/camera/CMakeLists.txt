# Acquisition over loopback GigE Vision (Aravis's in-process fake camera): prints one JSON object.
add_executable(bench_camera_acquisition bench_acquisition.cpp)
target_link_libraries(bench_camera_acquisition PRIVATE cell_camera_fake PkgConfig::ARAVIS
  nlohmann_json::nlohmann_json Threads::Threads)
cell_target_defaults(bench_camera_acquisition)
