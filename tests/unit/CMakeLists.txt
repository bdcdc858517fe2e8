cell_add_test(test_plc_io_clock SOURCES test_clock.cpp LIBS plc_io)
