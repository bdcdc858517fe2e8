# cell_app: configuration, the real-time loop, the CLI. The only place where everything meets.
add_library(cell_app
  src/cell_loop.cpp
  src/field_io.cpp
  src/field_io_config.cpp
  src/inspector.cpp
  src/run_command.cpp
  src/sim_run.cpp
  src/sim_report.cpp
  src/event_store.cpp
  src/history_command.cpp
  src/plc_link.cpp
  src/inspect_command.cpp
  src/recipe_command.cpp
  src/calibrate_command.cpp
  src/cameras_command.cpp
  src/teach.cpp
  src/teach_command.cpp
  src/control_channel.cpp
  src/recipe_control.cpp
)
target_include_directories(cell_app PUBLIC include)
target_link_libraries(cell_app PUBLIC cell_vision cell_tracking cell_camera cell_sim plc_io recipes
  calibration spdlog::spdlog fmt::fmt nlohmann_json::nlohmann_json PkgConfig::SQLITE)
cell_target_defaults(cell_app)

add_executable(cell src/main.cpp)
target_link_libraries(cell PRIVATE cell_app)
cell_target_defaults(cell)
