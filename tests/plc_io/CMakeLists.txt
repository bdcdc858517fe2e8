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
cell_add_test(test_plc_io_gpio_hw SOURCES test_gpio_hardware.cpp LIBS plc_io LABELS hardware)
set_tests_properties(test_plc_io_gpio_hw PROPERTIES SKIP_REGULAR_EXPRESSION "SKIPPED:")
