# bench_plc_io: Modbus read latency with 16 clients polling while the simulated line runs flat
# out, the line's throughput with and without them, the actuation thread's lateness, and the
# machine's own stalls of a thread at the actuation's priority (host_stalls). JSON.
add_executable(bench_plc_io bench_modbus.cpp)
target_link_libraries(bench_plc_io PRIVATE cell_app plc_io)
cell_target_defaults(bench_plc_io)
