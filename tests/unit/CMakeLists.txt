cell_add_test(test_plc_io_clock SOURCES test_clock.cpp LIBS plc_io LABELS unit)
cell_add_test(test_detector SOURCES test_detector.cpp LIBS cell_vision LABELS unit)
cell_add_test(test_tracking SOURCES test_tracking.cpp LIBS cell_tracking LABELS unit)
cell_add_test(test_event_store SOURCES test_event_store.cpp LIBS cell_app LABELS unit)
cell_add_test(test_records SOURCES test_records.cpp LIBS cell_services LABELS unit)
# The run table's total over several runs (sum_tables, its JSON).
cell_add_test(test_report SOURCES test_report.cpp LIBS cell_line LABELS unit)
