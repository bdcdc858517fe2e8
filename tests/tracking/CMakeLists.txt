# The pan/tilt aim controller (pure): literal inputs and closed loops against a head model.
cell_add_test(test_aim_controller SOURCES test_aim_controller.cpp LIBS cell_tracking LABELS unit)
# The simulator's head and the simulated camera's view from its pose.
cell_add_test(test_sim_head SOURCES test_sim_head.cpp LIBS cell_sim calibration LABELS unit)
# The controller in a closed loop with the sim head and the camera's view from it.
cell_add_test(test_follow_sim SOURCES test_follow_sim.cpp LIBS cell_tracking cell_sim LABELS unit)
