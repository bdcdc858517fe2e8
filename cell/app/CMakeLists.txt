# cell_app: main, the commands and the composition root. The only place where everything meets.
add_library(cell_app
  src/field_io.cpp
  src/line_file.cpp
  src/composition.cpp
  src/head_devices.cpp
  src/head_recording.cpp
  src/head_plot_command.cpp
  src/recording_camera.cpp
  src/line_command.cpp
  src/run_command.cpp
  src/sim_run.cpp
  src/history_command.cpp
  src/events_command.cpp
  src/show_command.cpp
  src/records_cli.cpp
  src/inspect_command.cpp
  src/recipe_command.cpp
  src/calibrate_command.cpp
  src/cameras_command.cpp
  src/teach.cpp
  src/teach_command.cpp
  src/hmi_command.cpp
  src/report_command.cpp
)
target_include_directories(cell_app PUBLIC include)
target_link_libraries(cell_app PUBLIC cell_line cell_services cell_plant cell_vision cell_tracking cell_camera cell_sim plc_io recipes
  calibration spdlog::spdlog fmt::fmt nlohmann_json::nlohmann_json PkgConfig::SQLITE)
cell_target_defaults(cell_app)

add_executable(cell src/main.cpp)
target_link_libraries(cell PRIVATE cell_app)
cell_target_defaults(cell)
