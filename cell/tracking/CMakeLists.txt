# cell_tracking: belt frame, part tracker, reject scheduler, pan/tilt aim. Pure logic, time injected.
add_library(cell_tracking
  src/tracker.cpp
  src/reject_scheduler.cpp
  src/aim_controller.cpp
)
target_include_directories(cell_tracking PUBLIC include)
target_link_libraries(cell_tracking PUBLIC calibration plc_io)  # plc_io: the head's pose and limits (plain structs)
cell_target_defaults(cell_tracking)
