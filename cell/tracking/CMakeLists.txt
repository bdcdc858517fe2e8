# cell_tracking: belt frame, part tracker, reject scheduler, pan/tilt aim. Pure logic, time injected.
add_library(cell_tracking
  src/tracker.cpp
  src/reject_scheduler.cpp
)
target_include_directories(cell_tracking PUBLIC include)
target_link_libraries(cell_tracking PUBLIC calibration)
cell_target_defaults(cell_tracking)
