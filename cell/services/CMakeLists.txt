# cell_services: what the cell serves beside the line. The PLC link (Modbus TCP register map), the
# operator's control channel (Unix socket), recipe switching for both, and the records: the event
# store (SQLite), its writer thread, and the pictures and clips of rejects.
add_library(cell_services
  src/plc_link.cpp
  src/cell_faults.cpp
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

# cell_plant: the operator's screen and the plant's view of the cell. The live feed (the loop's
# snapshot hand-off), the web HMI (cpp-httplib) with /metrics, the records the pages read, the
# MQTT publisher (libmosquitto) with its durable queue, and systemd's notify/watchdog protocol.
include(web/embed_assets.cmake)
cell_embed_web_assets(${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp)
add_library(cell_plant
  src/live_feed.cpp
  src/hmi_auth.cpp
  src/metrics.cpp
  src/records_view.cpp
  src/web_server.cpp
  src/mqtt_publisher.cpp
  src/durable_queue.cpp
  src/systemd_notify.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp
)
target_include_directories(cell_plant PUBLIC include PRIVATE src)
target_link_libraries(cell_plant PUBLIC cell_services opencv_imgcodecs opencv_imgproc
  PRIVATE PkgConfig::HTTPLIB PkgConfig::MOSQUITTO PkgConfig::SYSTEMD OpenSSL::Crypto)
cell_target_defaults(cell_plant)
