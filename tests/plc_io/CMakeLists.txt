# plc_io tests. unit: pure parts; integration: the server on loopback against our own frames and
# against independent clients (pymodbus, mbpoll), remote I/O against a libmodbus peer.
cell_add_test(test_plc_io_words SOURCES test_register_words.cpp LIBS plc_io LABELS unit)
cell_add_test(test_plc_io_frame SOURCES test_modbus_frame.cpp LIBS plc_io LABELS unit)
cell_add_test(test_plc_io_map SOURCES test_plc_map.cpp LIBS plc_io LABELS unit)
cell_add_test(test_plc_io_belt_history SOURCES test_belt_history.cpp LIBS plc_io LABELS unit)
cell_add_test(test_plc_io_server SOURCES test_modbus_server.cpp LIBS plc_io LABELS integration)
cell_add_test(test_plc_io_clients SOURCES test_independent_clients.cpp LIBS plc_io nlohmann_json::nlohmann_json
  LABELS integration)
cell_add_test(test_plc_io_remote_io SOURCES test_remote_io.cpp LIBS plc_io LABELS integration)
cell_add_test(test_plc_io_belt_encoder SOURCES test_belt_encoder.cpp LIBS plc_io LABELS integration)
cell_add_test(test_plc_io_stress SOURCES test_modbus_stress.cpp LIBS plc_io LABELS integration)
cell_add_test(test_plc_io_field SOURCES test_field_io.cpp LIBS plc_io LABELS unit)
# GPIO hardware acceptance: runs where a gpiochip exists, else exits 77 (skipped); its own main.
add_executable(test_plc_io_gpio_hw test_gpio_hardware.cpp)
target_link_libraries(test_plc_io_gpio_hw PRIVATE plc_io doctest::doctest)
cell_target_defaults(test_plc_io_gpio_hw)
add_test(NAME test_plc_io_gpio_hw COMMAND test_plc_io_gpio_hw)
set_tests_properties(test_plc_io_gpio_hw PROPERTIES LABELS hardware SKIP_RETURN_CODE 77)
# Pan/tilt head drivers against peers: Pelco-D and Maestro over a pseudo-terminal pair, PWM
# against a sysfs tree made by the test.
cell_add_test(test_plc_io_pan_tilt SOURCES test_pan_tilt_drivers.cpp LIBS plc_io LABELS integration)
# Pan/tilt hardware acceptance: runs where a head is named by env var, else exits 77 (skipped).
add_executable(test_plc_io_pan_tilt_hw test_pan_tilt_hardware.cpp)
target_link_libraries(test_plc_io_pan_tilt_hw PRIVATE plc_io doctest::doctest)
cell_target_defaults(test_plc_io_pan_tilt_hw)
add_test(NAME test_plc_io_pan_tilt_hw COMMAND test_plc_io_pan_tilt_hw)
set_tests_properties(test_plc_io_pan_tilt_hw PROPERTIES LABELS hardware SKIP_RETURN_CODE 77)
