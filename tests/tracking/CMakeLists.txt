# The pan/tilt aim controller (pure): literal inputs and closed loops against a head model.
cell_add_test(test_aim_controller SOURCES test_aim_controller.cpp LIBS cell_tracking LABELS unit)
