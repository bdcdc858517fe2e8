#include "cell/app/sim_run.hpp"

namespace cell::app {

LineConfig to_line_config(const SimRunOptions& o) {
  LineConfig c;
  c.camera_config.kind = camera::CameraKind::sim;
  c.sim.products = o.product == "both" ? std::vector<std::string>{"can", "gear"} : std::vector<std::string>{o.product};
  c.sim.parts = o.parts;
  c.sim.speed_mm_s = o.speed_mm_s;
  c.sim.defect_rate = o.defect_rate;
  c.sim.seed = o.seed;
  c.sim.noise_sigma = o.noise_sigma;
  c.sim.motion_blur = o.motion_blur;
  c.sim.exposure_us = o.exposure_us;
  c.sim.arm_latency_ms = o.arm_latency_ms;
  c.sim.can_recipe = o.can_recipe;
  c.sim.gear_recipe = o.gear_recipe;
  c.frame_rate_hz = o.frame_rate_hz;
  c.px_per_mm = o.px_per_mm;
  c.width_px = o.width;
  c.height_px = o.height;
  c.arm_x_mm = o.arm_x_mm;
  c.arm_latency_ms = o.arm_latency_ms;
  c.clock = o.real_time ? ClockKind::wall : ClockKind::virtual_time;
  c.cpu = o.frame_loop_cpu;
  c.records.db = o.db_path;
  c.plc = o.modbus_port >= 0;
  if (c.plc) c.plc_server.port = static_cast<std::uint16_t>(o.modbus_port);
  c.plc_server.bind_address = o.modbus_bind;
  c.plc_server.map.plc_watchdog_ns = plc_io::ns_from_ms(o.plc_watchdog_ms);
  c.recipe_change_interval_ms = o.recipe_change_interval_ms;
  c.linger_s = o.linger_s;
  c.control_socket = o.control_path;
  c.recipe_library = o.recipes_dir;
  c.field_io = o.field_io;
  c.calibration = o.calibration;
  return c;
}

RunResult run_simulated_line(const SimRunOptions& o, bool show_progress) {
  RunHooks hooks;
  hooks.faults = o.faults;
  hooks.speed_changes = o.speed_changes;
  hooks.each_cycle = o.each_cycle;
  hooks.wrap_camera = o.wrap_camera;
  hooks.show_progress = show_progress;
  return run_line(to_line_config(o), hooks);
}

double min_whole_view_frame_rate_hz(const SimRunOptions& o) { return min_whole_view_frame_rate_hz(to_line_config(o)); }

}  // namespace cell::app
