# cell_services: what the cell serves beside the line. The PLC link (Modbus TCP register map), the
# operator's control channel (Unix socket), recipe switching for both, the event store (SQLite).
add_library(cell_services
  src/plc_link.cpp
  src/control_channel.cpp
  src/recipe_control.cpp
  src/event_store.cpp
)
target_include_directories(cell_services PUBLIC include)
target_link_libraries(cell_services PUBLIC cell_line plc_io recipes spdlog::spdlog fmt::fmt
  nlohmann_json::nlohmann_json PkgConfig::SQLITE)
cell_target_defaults(cell_services)
