#pragma once
// The reject arm's defaults, declared once: the loop's parameters, the line file, the field I/O,
// the actuator, the confirmation watcher and the simulator all start from these.
namespace plc_io::reject_defaults {

inline constexpr double arm_x_mm = 300.0;            // the arm, downstream of the optical axis
inline constexpr double latency_ms = 15.0;           // command to strike
inline constexpr double pulse_ms = 20.0;             // how long the output is held at its reject level
inline constexpr double confirm_window_ms = 150.0;   // from the pulse to the latest acceptable confirmation

}  // namespace plc_io::reject_defaults
