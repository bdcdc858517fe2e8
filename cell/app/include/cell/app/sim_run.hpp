#pragma once
// The simulated line's run as the tests describe it: the shipped sim line file's values with a
// few changed, and what only tests inject (faults, a speed profile, a hook after every cycle).
// run_simulated_line is run_line on that configuration.
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "calibration/calibration.hpp"
#include "cell/app/composition.hpp"
#include "cell/app/field_io.hpp"

namespace cell::app {

struct SimRunOptions {
  std::string product = "both";
  int parts = 100;
  double speed_mm_s = 40.0;
  std::vector<sim::SpeedChange> speed_changes;  // the belt's speed profile after the start (tests)
  double defect_rate = 0.25;
  std::uint64_t seed = 1;
  double frame_rate_hz = 0.0;
  double px_per_mm = 3.0;
  int width = 640;
  int height = 480;
  double noise_sigma = 2.0;
  bool motion_blur = false;
  double exposure_us = 100.0;
  double arm_x_mm = plc_io::reject_defaults::arm_x_mm;
  double arm_latency_ms = plc_io::reject_defaults::latency_ms;
  bool real_time = false;
  int frame_loop_cpu = -1;
  std::string db_path;
  int modbus_port = -1;                 // serve the PLC map on this port (0: any free); -1: no PLC link
  std::string modbus_bind = "127.0.0.1";
  double linger_s = 0.0;
  double plc_watchdog_ms = 0.0;
  double recipe_change_interval_ms = 1000.0;  // the PLC's recipe changes: at most one prepared this often
  std::string control_path;
  std::string recipes_dir = "recipes/products";
  std::string can_recipe = "can330";
  std::string gear_recipe = "gear20";
  FieldIoConfig field_io;
  std::optional<calibration::Calibration> calibration;
  sim::SimFaults faults;
  std::function<void(line::CellLoop&)> each_cycle;
  decltype(RunHooks::wrap_camera) wrap_camera;
};

LineConfig to_line_config(const SimRunOptions& options);
RunResult run_simulated_line(const SimRunOptions& options, bool show_progress);
double min_whole_view_frame_rate_hz(const SimRunOptions& options);

}  // namespace cell::app
