# The PLC's recipe-change storm beside the real-time simulated line: the frame loop's lag with and
# without it (JSON on stdout).
add_executable(bench_recipe_storm bench_recipe_storm.cpp)
target_link_libraries(bench_recipe_storm PRIVATE cell_app)
target_compile_definitions(bench_recipe_storm PRIVATE CELL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
cell_target_defaults(bench_recipe_storm)
# Replay throughput through the whole cell (prints JSON; never passes or fails on time).
add_executable(bench_replay bench_replay.cpp)
target_link_libraries(bench_replay PRIVATE cell_app nlohmann_json::nlohmann_json)
cell_target_defaults(bench_replay)

# What serving the HMI to 10 polling clients costs the frame loop, and the live view's latency.
add_executable(bench_hmi bench_hmi.cpp)
target_link_libraries(bench_hmi PRIVATE cell_app nlohmann_json::nlohmann_json PkgConfig::HTTPLIB)
cell_target_defaults(bench_hmi)
