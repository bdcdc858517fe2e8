# Matcher benchmark: prints one JSON object; every figure next to its baseline from the same run.
add_executable(bench_match bench_match.cpp)
target_include_directories(bench_match PRIVATE ${PROJECT_SOURCE_DIR}/cell/vision/src)
target_link_libraries(bench_match PRIVATE cell_vision nlohmann_json::nlohmann_json)
cell_target_defaults(bench_match)
