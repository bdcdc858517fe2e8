# plc_io: every wire to the outside, and the device interfaces (RejectOutput, BeltPosition,
# PanTiltHead). Each device has a real backend and a simulated twin.
add_library(plc_io
  src/clock.cpp
  src/log.cpp
  src/io_status.cpp
  src/register_words.cpp
  src/modbus_frame.cpp
  src/plc_map.cpp
  src/modbus_session.cpp
  src/modbus_server.cpp
  src/log.cpp
  src/modbus_link.cpp
  src/modbus_coil_reject_output.cpp
  src/actuator.cpp
  src/belt_history.cpp
  src/belt_sources.cpp
  src/quadrature.cpp
  src/reject_confirm.cpp
  src/gpio.cpp
  src/modbus_edge_input.cpp
  src/serial_port.cpp
  src/pan_tilt_pelco_d.cpp
  src/pan_tilt_servo.cpp
  src/pan_tilt_maestro.cpp
  src/pan_tilt_pwm.cpp
)
target_include_directories(plc_io PUBLIC include)
target_link_libraries(plc_io PUBLIC Threads::Threads spdlog::spdlog fmt::fmt PkgConfig::MODBUS PkgConfig::GPIOD)
cell_target_defaults(plc_io)
