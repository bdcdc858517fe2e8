# cell_services: what the cell serves beside the line. The PLC link (Modbus TCP register map), the
# operator's control channel (Unix socket), recipe switching for both, and the records: the event
# store (SQLite), its writer thread, and the pictures and clips of rejects.
add_library(cell_services
  src/plc_link.cpp
  src/control_channel.cpp
  src/recipe_control.cpp
  src/event_store.cpp
  src/event_store_query.cpp
  src/records.cpp
  src/records_config.cpp
  src/pictures.cpp
  src/line_records.cpp
)
target_include_directories(cell_services PUBLIC include)
target_link_libraries(cell_services PUBLIC cell_line plc_io recipes spdlog::spdlog fmt::fmt
  nlohmann_json::nlohmann_json PkgConfig::SQLITE)
cell_target_defaults(cell_services)
