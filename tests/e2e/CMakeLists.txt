cell_add_test(test_e2e_sim_line SOURCES test_sim_line.cpp LIBS cell_app LABELS e2e)
