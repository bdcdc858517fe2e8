# Replay throughput through the whole cell (prints JSON; never passes or fails on time).
add_executable(bench_replay bench_replay.cpp)
target_link_libraries(bench_replay PRIVATE cell_app nlohmann_json::nlohmann_json)
cell_target_defaults(bench_replay)

# What serving the HMI to 10 polling clients costs the frame loop, and the live view's latency.
add_executable(bench_hmi bench_hmi.cpp)
target_link_libraries(bench_hmi PRIVATE cell_app nlohmann_json::nlohmann_json PkgConfig::HTTPLIB)
cell_target_defaults(bench_hmi)
