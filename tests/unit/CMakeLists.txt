cell_add_test(test_plc_io_clock SOURCES test_clock.cpp LIBS plc_io LABELS unit)
cell_add_test(test_detector SOURCES test_detector.cpp LIBS cell_vision LABELS unit)
cell_add_test(test_tracking SOURCES test_tracking.cpp LIBS cell_tracking LABELS unit)
cell_add_test(test_event_store SOURCES test_event_store.cpp LIBS cell_app LABELS unit)
