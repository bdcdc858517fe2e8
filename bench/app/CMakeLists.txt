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
target_include_directories(bench_hmi PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_compile_definitions(bench_hmi PRIVATE CELL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
cell_target_defaults(bench_hmi)
# What the HMI with one polling client costs the `cell run` process in CPU and memory, against the
# same run without it (JSON on stdout; the client's own work is not counted).
add_executable(bench_hmi_cost bench_hmi_cost.cpp)
target_link_libraries(bench_hmi_cost PRIVATE cell_app nlohmann_json::nlohmann_json PkgConfig::HTTPLIB)
target_include_directories(bench_hmi_cost PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_compile_definitions(bench_hmi_cost PRIVATE CELL_SOURCE_DIR="${PROJECT_SOURCE_DIR}" CELL_BINARY="$<TARGET_FILE:cell>")
add_dependencies(bench_hmi_cost cell)
cell_target_defaults(bench_hmi_cost)
