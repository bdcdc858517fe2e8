# cell_line: the line itself. The frame loop (grab -> detect -> track -> inspect -> decide ->
# reject), the inspection policy, the counters, the timing faults and the safe state. It talks to
# devices only through their interfaces and knows nothing of the simulator.
add_library(cell_line
  src/cell_loop.cpp
  src/inspector.cpp
  src/truth.cpp
  src/report.cpp
  src/head_follow.cpp
)
target_include_directories(cell_line PUBLIC include)
target_link_libraries(cell_line PUBLIC cell_vision cell_tracking cell_camera plc_io recipes calibration
  spdlog::spdlog fmt::fmt nlohmann_json::nlohmann_json)
cell_target_defaults(cell_line)
