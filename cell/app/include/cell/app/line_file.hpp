#pragma once
// The line file (`cell run --line FILE`, docs/line.md): one YAML file that describes a whole cell:
// its camera, calibration, recipes, inspection zone, reject arm, field I/O, PLC server, control
// socket and records, and, for the simulated line, what the belt carries. It is validated once, at
// start-up, into LineConfig (every error names the file, the key and its line; unknown keys, and a
// kind's keys under another kind, are refused); the composition root builds every device and
// service from it. Every key is declared once (line_file.cpp) with its type, unit, default, range
// and description: `cell line schema` prints that table and docs/line.md holds it.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "calibration/calibration.hpp"
#include "cell/app/field_io.hpp"
#include "cell/camera/make_camera.hpp"
#include "cell/services/mqtt_publisher.hpp"
#include "cell/sim/line.hpp"
#include "cell/services/web_server.hpp"
#include "cell/services/records_config.hpp"
#include "cell/tracking/aim_controller.hpp"
#include "plc_io/pan_tilt_maestro.hpp"
#include "plc_io/pan_tilt_pelco_d.hpp"
#include "plc_io/pan_tilt_pwm.hpp"
#include "plc_io/modbus_server.hpp"
#include "safe_input/expected.hpp"
#include "safe_input/input_error.hpp"

namespace cell::app {

enum class ClockKind { automatic, virtual_time, wall };

// What the simulated line carries (camera kind sim only): products in turn, each with its recipe.
struct SimScenario {
  std::vector<std::string> products{"can", "gear"};
  std::string can_recipe = "can330";
  std::string gear_recipe = "gear20";
  int parts = 100;                 // per product
  double speed_mm_s = 40.0;
  double defect_rate = 0.25;
  std::uint64_t seed = 1;          // product i runs with seed + i
  double noise_sigma = 2.0;
  bool motion_blur = false;
  double exposure_us = 100.0;
  double arm_latency_ms = plc_io::reject_defaults::latency_ms;  // the simulated arm's true latency (the cell knows reject.latency_ms)
  double gap_min_mm = sim::LineConfig{}.gap_min_mm;  // free belt between consecutive parts, drawn in [min, max]
  double gap_max_mm = sim::LineConfig{}.gap_max_mm;
  int rounds = 1;                  // the products this many times over (new seeds each round); 0: until stopped
};

enum class HeadKind { none, sim, pelco_d, maestro, pwm };

// A head follows with a second camera on it (follow_camera) unless the line file puts the
// inspection camera on it (head.arrangement: inspection_on_head).
inline tracking::AimConfig follow_camera_aim() {
  tracking::AimConfig a;
  a.arrangement = tracking::Arrangement::follow_camera;
  return a;
}

// The pan/tilt head (docs/pan-tilt.md): which driver, the aim controller's settings, and the
// head's geometry when the calibration file holds none. The limits are the controller's and every
// driver's (a servo head narrows them to what its servos reach); home is also where a servo head
// parks.
struct HeadConfig {
  HeadKind kind = HeadKind::none;
  tracking::AimConfig aim = follow_camera_aim();
  // The geometry without a calibration's head section: a down-looking camera whose pan follows
  // the belt (calibration::down_looking_head), its principal point at the head camera's centre.
  double focal_px = 1200.0;
  double pivot_height_mm = 440.0;
  double camera_below_pivot_mm = 40.0;
  double sim_lag_ms = 20.0;  // the simulated head's true command-to-motion lag
  // inspection_on_head: a frame is inspected only with the head this close to home (each axis).
  double home_tolerance_deg = 0.02;
  // inspection_on_head: the parts in frames taken away are tracked through the head's pose.
  bool track_away = true;
  plc_io::PelcoDConfig pelco_d;
  plc_io::MaestroConfig maestro;
  plc_io::PwmServoConfig pwm;
};

struct LineConfig {
  std::filesystem::path file;      // where it was read from ("" when built in code)
  std::string name = "cell";

  camera::CameraConfig camera_config;  // its kind, and each kind's own settings
  int width_px = 640;              // sim: rendered; aravis: the region of interest
  int height_px = 480;
  double frame_rate_hz = 0.0;      // 0: sim: auto; file: the footage's own; aravis: 30; v4l2: the device's
  double frame_timeout_ms = 0.0;   // the frame watchdog; 0: three frame periods

  // The belt frame the cell works in: a calibration file, else the ideal frame at px_per_mm.
  std::filesystem::path calibration_file;
  std::optional<calibration::Calibration> calibration;  // loaded from calibration_file
  double px_per_mm = 3.0;
  std::optional<double> axis_x_px, axis_y_px;  // default: the image centre

  std::filesystem::path recipe_library = "recipes/products";
  std::string active_recipe;       // name or number; sim: each product's recipe

  std::optional<double> trigger_x_mm;  // default: half way from where a part is first whole to the axis
  std::optional<double> exit_x_mm;     // default: the view's downstream edge

  double arm_x_mm = plc_io::reject_defaults::arm_x_mm;
  double arm_latency_ms = plc_io::reject_defaults::latency_ms;
  double strike_tolerance_mm = 1.0;
  // The aim's own worst error (the leading edge measured from the views): the pulse's timing gets
  // the rest of the tolerance. 0.7 mm: above the simulated line's worst measured (0.645 mm over 40
  // seeds of 200 cans and 200 gears at 40 and at 2000 mm/s; 0.575 mm over 10 000 cans at 2000 mm/s).
  double aim_budget_mm = 0.7;
  FieldIoConfig field_io;
  HeadConfig head;

  bool plc = false;
  plc_io::ModbusServerConfig plc_server;  // bind address, port, unit, word order, watchdog, who may write
  double recipe_change_interval_ms = 1000.0;  // the PLC's recipe changes: at most one prepared this often

  std::filesystem::path control_socket;
  services::RecordsConfig records;  // the database, the shifts, the pictures and their budget

  bool hmi = false;                        // the web HMI and /metrics
  services::WebConfig web;
  int hmi_frame_interval_ms = 200;
  bool mqtt = false;
  services::MqttConfig mqtt_config;        // its `cell` is line.name

  ClockKind clock = ClockKind::automatic;
  int cpu = -1;
  int realtime_priority = 0;  // SCHED_FIFO of the frame loop and camera threads (real time); 0: normal
  double max_frame_lag_ms = 0.0;   // 0: three frame periods
  double linger_s = 0.0;

  SimScenario sim;

  bool simulated() const { return camera_config.kind == camera::CameraKind::sim; }
  bool live_camera() const {
    return camera_config.kind == camera::CameraKind::aravis || camera_config.kind == camera::CameraKind::v4l2;
  }
  bool wall_clock() const { return clock == ClockKind::automatic ? live_camera() : clock == ClockKind::wall; }
};

// Reads and validates a line file; relative paths in it are taken from the file's folder.
safe_input::Expected<LineConfig, safe_input::InputError> load_line_file(const std::filesystem::path& file);
// The field-I/O sections alone (`cell run --io FILE`, a shortcut for a line file's three sections).
safe_input::Expected<FieldIoConfig, safe_input::InputError> load_field_io(const std::filesystem::path& file);

// Every key with its value, defaults filled in, as a line file would hold it (`cell line check`).
std::string to_yaml(const LineConfig& config);
// The Markdown table of every key (`cell line schema`, docs/line.md).
std::string line_schema_markdown();

}  // namespace cell::app
