// `cell run`: the cell a line file describes (by default the shipped simulated line,
// config/sim-line.yaml), with the command line's options over the file's values.
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "cell/app/commands.hpp"
#include "cell/app/composition.hpp"
#include "cell/app/line_file.hpp"
#include "plc_io/log.hpp"

namespace cell::app {
namespace {

constexpr const char* kDefaultLineFile = "config/sim-line.yaml";

std::atomic<bool> g_stop{false};
extern "C" void on_stop_signal(int) { g_stop.store(true); }

// What the command line sets over the line file; only what was given.
struct Overrides {
  std::string line_file;
  std::optional<std::string> product, camera, recipe, recipes_dir, can_recipe, gear_recipe, modbus_bind, modbus_writes,
      control, db, io_file, calibration_file, truth_file, write_truth, record_dir, head_law;
  std::vector<std::string> modbus_allow;
  std::string record_format = "ffv1";
  std::optional<int> parts, width, height, cpu, realtime_priority, modbus_port;
  std::optional<double> speed, defect_rate, fps, px_per_mm, noise, exposure_us, arm_x, arm_latency_ms, linger_s,
      plc_watchdog_ms, hang_after_s;
  std::optional<std::uint64_t> seed;
  bool motion_blur = false, real_time = false, json = false;
  std::string events_path, event_stream_path;
};

void refuse_unless_sim(const LineConfig& c, bool given, const char* option) {
  if (given && !c.simulated())
    throw std::runtime_error(fmt::format("{}: applies to the simulated line, and the camera is not the simulator's", option));
}

// `--camera KIND:ARG` (sim, file:PATH, aravis[:ID], v4l2:DEVICE) over the line file's camera.
void apply_camera(LineConfig& c, const std::string& spec) {
  try {
    c.camera_config = camera::parse_camera_shorthand(spec, c.camera_config);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(e.what());
  }
  if (c.simulated()) return;
  // Another camera has no simulated arm, sensor or belt: the twins give way to what footage has.
  using R = RejectOutputKind;
  if (c.field_io.reject == R::sim) c.field_io.reject = R::none;
  if (c.field_io.confirm == ConfirmInputKind::sim) c.field_io.confirm = ConfirmInputKind::none;
  if (c.field_io.part_sensor == PartSensorKind::sim) c.field_io.part_sensor = PartSensorKind::none;
  if (c.field_io.encoder == EncoderKind::sim)
    c.field_io.encoder = c.camera_config.kind == camera::CameraKind::file ? EncoderKind::recorded : EncoderKind::configured_speed;
}

LineConfig configuration(const Overrides& o) {
  LineConfig c;
  const bool given_file = !o.line_file.empty();
  const std::string file = given_file ? o.line_file : kDefaultLineFile;
  if (given_file || std::filesystem::exists(file)) {
    auto loaded = load_line_file(file);
    if (!loaded) throw std::runtime_error(loaded.error().message());
    c = loaded.value();
  }
  if (o.camera) apply_camera(c, *o.camera);
  const bool sim = c.simulated();
  refuse_unless_sim(c, o.product.has_value(), "--product");
  refuse_unless_sim(c, o.parts.has_value(), "--parts");
  refuse_unless_sim(c, o.defect_rate.has_value(), "--defect-rate");
  refuse_unless_sim(c, o.seed.has_value(), "--seed");
  refuse_unless_sim(c, o.noise.has_value(), "--noise");
  refuse_unless_sim(c, o.motion_blur, "--motion-blur");
  if (o.product) c.sim.products = *o.product == "both" ? std::vector<std::string>{"can", "gear"} : std::vector<std::string>{*o.product};
  if (o.parts) c.sim.parts = *o.parts;
  refuse_unless_sim(c, o.head_law.has_value(), "--head");
  if (o.head_law) {
    if (c.head.kind == HeadKind::none) c.head.kind = HeadKind::sim;
    c.head.aim.law = *o.head_law == "predictive" ? tracking::AimLaw::predictive : tracking::AimLaw::region_division;
  }
  if (o.speed) {
    if (sim) c.sim.speed_mm_s = *o.speed;
    else c.field_io.configured_speed_mm_s = *o.speed;
  }
  if (o.defect_rate) c.sim.defect_rate = *o.defect_rate;
  if (o.seed) c.sim.seed = *o.seed;
  if (o.fps) c.frame_rate_hz = *o.fps;
  if (o.px_per_mm) c.px_per_mm = *o.px_per_mm;
  if (o.width) c.width_px = *o.width;
  if (o.height) c.height_px = *o.height;
  if (o.noise) c.sim.noise_sigma = *o.noise;
  if (o.motion_blur) c.sim.motion_blur = true;
  if (o.exposure_us) c.sim.exposure_us = c.camera_config.aravis.exposure_time_us = *o.exposure_us;
  if (o.arm_x) c.arm_x_mm = *o.arm_x;
  if (o.arm_latency_ms) c.arm_latency_ms = c.sim.arm_latency_ms = *o.arm_latency_ms;
  if (o.real_time) c.clock = ClockKind::wall;
  if (o.cpu) c.cpu = *o.cpu;
  if (o.realtime_priority) c.realtime_priority = *o.realtime_priority;
  if (o.modbus_port) c.plc = true, c.plc_server.port = static_cast<std::uint16_t>(*o.modbus_port);
  if (o.modbus_bind) c.plc_server.bind_address = *o.modbus_bind;
  if (o.modbus_writes)
    c.plc_server.writes = *o.modbus_writes == "any"    ? plc_io::WritePolicy::any
                          : *o.modbus_writes == "none" ? plc_io::WritePolicy::none
                                                       : plc_io::WritePolicy::allow_list;
  if (!o.modbus_allow.empty()) c.plc_server.write_allow_list = o.modbus_allow;
  if (o.linger_s) c.linger_s = *o.linger_s;
  if (o.plc_watchdog_ms) c.plc_server.map.plc_watchdog_ns = plc_io::ns_from_ms(*o.plc_watchdog_ms);
  if (o.recipes_dir) c.recipe_library = *o.recipes_dir;
  if (o.recipe) c.active_recipe = *o.recipe;
  if (o.can_recipe) c.sim.can_recipe = *o.can_recipe;
  if (o.gear_recipe) c.sim.gear_recipe = *o.gear_recipe;
  if (o.control) c.control_socket = *o.control;
  if (o.db) c.records.db = *o.db;
  if (o.io_file) {
    auto io = load_field_io(*o.io_file);
    if (!io) throw std::runtime_error(io.error().message());
    c.field_io = io.value();
  }
  if (o.calibration_file) {
    auto cal = calibration::load_calibration(*o.calibration_file);
    if (!cal) throw std::runtime_error(cal.error().message());
    c.calibration_file = *o.calibration_file;
    c.calibration = cal.value();
  }
  if (c.plc_server.writes != plc_io::WritePolicy::allow_list && !c.plc_server.write_allow_list.empty())
    throw std::runtime_error("--modbus-writes: allow_list, since writers are listed (--modbus-allow, the line file's "
                             "plc.allow)");
  if (c.plc) {
    if (const std::string why = plc_io::validate(c.plc_server); !why.empty())
      throw std::runtime_error("the PLC server (--modbus, --modbus-bind, --modbus-writes, --modbus-allow, the line "
                               "file's plc section): " + why);
  }
  if (!sim && c.active_recipe.empty()) throw std::runtime_error("--recipe: the recipe to judge the footage or camera by");
  return c;
}

int run_and_report(const Overrides& o, const LineConfig& c) {
  std::ofstream events;
  if (!o.events_path.empty()) {
    events.open(o.events_path, std::ios::trunc);
    if (!events) throw CLI::ValidationError("--events", "cannot write " + o.events_path);
  }
  RunHooks hooks;
  // Each verdict as it is published, one line flushed at once: what a crash leaves in the file was
  // published, and so is in the records.
  std::ofstream stream;
  if (!o.event_stream_path.empty()) {
    stream.open(o.event_stream_path, std::ios::app);
    if (!stream) throw CLI::ValidationError("--event-stream", "cannot write " + o.event_stream_path);
    hooks.on_published = [&stream](const services::PartRecord& r) {
      nlohmann::json j = line::event_json(r.event, std::nullopt, false);
      j["record"] = r.seq;
      j["run"] = r.run;
      j["batch"] = r.batch;
      stream << j.dump() << std::endl;
    };
  }
  hooks.show_progress = !o.json && isatty(STDERR_FILENO);
  hooks.stop = &g_stop;
  if (o.write_truth) hooks.write_truth = *o.write_truth;
  if (o.record_dir) hooks.record_dir = *o.record_dir;
  hooks.record_format = o.record_format == "png"   ? camera::RecordingFormat::png
                        : o.record_format == "raw" ? camera::RecordingFormat::raw
                                                   : camera::RecordingFormat::ffv1;
  if (o.truth_file) {
    auto t = line::load_truth(*o.truth_file);
    if (!t) throw std::runtime_error(t.error().message());
    hooks.truth = t.value();
  }
  if (o.hang_after_s) {
    // The frame loop stops (its thread waits for ever) while every other thread goes on: what the
    // service's watchdog must catch, since only the loop pings it.
    const auto hang_at = std::chrono::steady_clock::now() + std::chrono::duration<double>(*o.hang_after_s);
    hooks.each_cycle = [hang_at](line::CellLoop&) {
      if (std::chrono::steady_clock::now() < hang_at) return;
      plc_io::logger("loop")->error("--hang-after-s: the frame loop hangs now");
      for (;;) std::this_thread::sleep_for(std::chrono::seconds(1));
    };
  }
  std::signal(SIGINT, on_stop_signal);
  std::signal(SIGTERM, on_stop_signal);
  const RunResult r = run_line(c, hooks);
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  for (const auto& v : r.verdicts) events << line::event_json(v.event, v.part, r.scored).dump() << '\n';
  const line::RunTable total = line::sum_tables(r.tables);
  const bool virtual_time = !c.wall_clock();
  if (o.json) {
    nlohmann::json j;
    j["seed"] = c.sim.seed;
    j["virtual_time"] = virtual_time;
    for (const auto& t : r.tables) j["products"][t.label] = line::to_json(t);
    j["total"] = line::to_json(total);
    j["stopped"] = r.stopped;
    j["elapsed_s"] = r.elapsed_s;
    std::cout << j.dump(2) << '\n';
  } else {
    std::cout << line::format_tables(r.tables);
    std::cout << fmt::format("elapsed {:.1f} s ({} time){}{}\n", r.elapsed_s, virtual_time ? "virtual" : "real",
                             c.simulated() ? fmt::format(", seed {}", c.sim.seed) : "",
                             r.stopped ? ", stopped by a signal" : "");
  }
  return total.all_right() ? 0 : 3;
}

}  // namespace

void add_run_command(CLI::App& cli) {
  auto o = std::make_shared<Overrides>();
  auto* run = cli.add_subcommand("run", "run the cell a line file describes (default: the simulated line, config/sim-line.yaml)");
  run->add_option("--line", o->line_file, "the line file (docs/line.md); default config/sim-line.yaml");
  run->add_option("--camera", o->camera, "the camera instead of the line file's: sim, file:PATH, aravis[:ID], v4l2:DEVICE");
  run->add_option("--recipe", o->recipe, "the recipe to start with, by name or number (not sim: required)");
  run->add_option("--truth", o->truth_file, "score the run against these known parts (docs/truth.md)");
  run->add_option("--write-truth", o->write_truth, "sim, one product: write the truth of what the line drew (docs/truth.md)");
  run->add_option("--record", o->record_dir,
                  "record every frame the camera delivers, losslessly, with its exposure time and belt travel, into "
                  "this new folder (replay: --camera file:DIR, encoder kind recorded; sim, both products: a folder each); "
                  "with a pan/tilt head also its trace, view and error picture (docs/pan-tilt.md)");
  run->add_option("--record-format", o->record_format,
                  "ffv1 (lossless video, small), png (one image a frame) or raw (uncompressed, fastest to replay)")
      ->check(CLI::IsMember({"ffv1", "png", "raw"}));
  run->add_option("--product", o->product, "sim: product to run, can, gear or both (cans, then gears)")
      ->check(CLI::IsMember({"can", "gear", "both"}));
  run->add_option("--parts", o->parts, "sim: parts per product")->check(CLI::Range(1, 10000000));
  run->add_option("--head", o->head_law,
                  "sim: a camera on the simulated pan/tilt head follows accepted parts downstream by this law, "
                  "predictive or region_division (the line file's head section, if any, with this law)")
      ->check(CLI::IsMember({"predictive", "region_division"}));
  run->add_option("--speed", o->speed, "belt speed, mm/s (sim: the simulated belt; else the configured speed)")
      ->check(CLI::Range(1.0, 5000.0));
  run->add_option("--defect-rate", o->defect_rate, "sim: fraction of defective parts")->check(CLI::Range(0.0, 1.0));
  run->add_option("--seed", o->seed, "sim: random seed: the same seed gives the same table");
  run->add_option("--fps", o->fps,
                  "camera frame rate, Hz; sim 0 = auto: at least 4 whole views of every part, never below 10 Hz "
                  "(40 mm/s: 10 Hz; 2000 mm/s: 55 Hz for cans, 42 Hz for gears); refused below one whole view of every "
                  "part where it is inspected (400 mm/s: 3.6 Hz for cans)");
  run->add_option("--px-per-mm", o->px_per_mm, "scale of the ideal belt frame (sim: the camera's)")->check(CLI::Range(1.0, 20.0));
  run->add_option("--width", o->width, "image width, px")->check(CLI::Range(64, 4096));
  run->add_option("--height", o->height, "image height, px")->check(CLI::Range(64, 4096));
  run->add_option("--noise", o->noise, "sim: sensor noise sigma, gray levels")->check(CLI::Range(0.0, 30.0));
  run->add_flag("--motion-blur", o->motion_blur, "sim: blur each frame by belt speed x exposure");
  run->add_option("--exposure-us", o->exposure_us, "exposure time, us (sim: the motion blur's length)");
  run->add_option("--arm-x", o->arm_x, "reject arm position downstream of the optical axis, mm");
  run->add_option("--arm-latency-ms", o->arm_latency_ms, "reject arm latency, ms");
  run->add_flag("--real-time", o->real_time, "run on the wall clock (live cameras always do)");
  run->add_option("--cpu", o->cpu, "run the frame loop (detect, inspect, decide) pinned to this CPU; default: unpinned")
      ->check(CLI::Range(0, 4095));
  run->add_option("--realtime-priority", o->realtime_priority,
                  "real time: SCHED_FIFO priority of the frame loop and camera threads, below the actuation's 80 "
                  "(loop.realtime_priority); default: normal priority")
      ->check(CLI::Range(0, 79));
  run->add_flag("--json", o->json, "print the table as one JSON object (keys in README)");
  run->add_option("--events", o->events_path, "write one JSON line per part to FILE");
  run->add_option("--event-stream", o->event_stream_path,
                  "append each verdict to FILE as one JSON line the moment it is published (with --db: once its "
                  "record has committed; `record` and `run` name it in the database), flushed line by line");
  run->add_option("--modbus", o->modbus_port,
                  "serve the PLC register map (docs/modbus-register-map.md) on this TCP port; 0 = any free "
                  "port (printed on stderr); a real line uses 502")->check(CLI::Range(0, 65535));
  run->add_option("--modbus-bind", o->modbus_bind,
                  "address the Modbus server binds; beyond loopback it needs --modbus-allow (or --modbus-writes any|none)");
  run->add_option("--modbus-writes", o->modbus_writes,
                  "who may write the PLC map: allow_list (the --modbus-allow addresses; with none listed, every "
                  "client of a loopback bind), any (every host that reaches the port) or none (read-only)")
      ->check(CLI::IsMember({"allow_list", "any", "none"}));
  run->add_option("--modbus-allow", o->modbus_allow,
                  "an IPv4 address that may write the PLC map (the PLC's); repeat for several; over plc.allow");
  run->add_option("--linger-s", o->linger_s, "keep serving the final state (PLC, control) this many seconds after the run")
      ->check(CLI::Range(0.0, 3600.0));
  run->add_option("--plc-watchdog-ms", o->plc_watchdog_ms,
                  "with --modbus: when the PLC's heartbeat (holding 2) stops this long, every part is rejected "
                  "(safe state, fault code 1) until it beats again; 0 = off")->check(CLI::Range(0.0, 600000.0));
  run->add_option("--hang-after-s", o->hang_after_s,
                  "a test of the service's watchdog: the frame loop hangs this long after the start (every other "
                  "thread goes on); only SIGKILL or the watchdog's SIGABRT ends the cell then")->check(CLI::Range(0.0, 86400.0));
  run->add_option("--recipes", o->recipes_dir, "recipe library folder");
  run->add_option("--can-recipe", o->can_recipe, "sim: recipe for the cans");
  run->add_option("--gear-recipe", o->gear_recipe, "sim: recipe for the gears");
  run->add_option("--control", o->control,
                  "serve the operator's control channel on this Unix socket (mode 0660): `cell recipe switch "
                  "NAME|NUMBER --control PATH` and `cell recipe active --control PATH`");
  run->add_option("--db", o->db, "record every verdict and the counters in this SQLite file (durable)");
  run->add_option("--io", o->io_file, "the field I/O sections (reject_output, confirm_input, encoder) from this file instead");
  run->add_option("--calibration", o->calibration_file,
                  "calibration file (written by `cell calibrate`, docs/calibration.md): the belt frame, lens and reject "
                  "arm the cell works with");
  run->footer("Exit status: 0 when the run ended cleanly and, scored against a truth (the simulator's, or --truth),\n"
              "every part was judged right and (sim) the arm struck every rejected part within the strike tolerance\n"
              "and nothing else; 3 otherwise; 2 when a file, an option or a device is refused at start-up.\n"
              "SIGINT or SIGTERM ends the run cleanly: the table is printed and every record flushed.");
  run->callback([o] {
    const LineConfig c = configuration(*o);
    // Frames too far apart for the belt's speed never show some parts whole: they would be rejected
    // uninspected, and a part seen only once not judged at all (a defective one passes). That is a
    // misconfigured camera, refused before the line starts.
    if (const double needed = min_whole_view_frame_rate_hz(c); c.frame_rate_hz > 0 && c.frame_rate_hz < needed)
      throw std::runtime_error(fmt::format("--fps {:g}: at {:g} mm/s the camera needs at least {:.2f} Hz to see every "
                                           "part whole once where it is inspected", c.frame_rate_hz, c.sim.speed_mm_s, needed));
    const int rc = run_and_report(*o, c);
    if (rc != 0) throw CLI::RuntimeError(rc);
  });
}

}  // namespace cell::app
