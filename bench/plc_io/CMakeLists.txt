# bench_plc_io: Modbus read latency with 16 clients polling while a frame loop runs flat out, the
# loop's throughput with and without them, and the actuation thread's lateness. Prints JSON.
add_executable(bench_plc_io bench_modbus.cpp)
target_link_libraries(bench_plc_io PRIVATE plc_io opencv_core opencv_imgproc)
cell_target_defaults(bench_plc_io)
