# bench_records: the frame thread's cost per part on records, a verdict's wait for publication,
# records written per second, and time range + reason queries over 5 million records. JSON.
add_executable(bench_records bench_records.cpp)
target_link_libraries(bench_records PRIVATE cell_services nlohmann_json::nlohmann_json opencv_imgproc PkgConfig::SQLITE)
cell_target_defaults(bench_records)
