// `cell run`: the simulated line (default) through the same loop a real line uses.
#include <unistd.h>

#include <fstream>
#include <iostream>
#include <memory>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "cell/app/commands.hpp"
#include "cell/app/sim_run.hpp"

namespace cell::app {

// The line, as the commands and the composition root speak of it.
using namespace cell::line;
namespace {

int run_and_report(const SimRunOptions& o) {
  std::ofstream events;
  if (!o.events_path.empty()) {
    events.open(o.events_path, std::ios::trunc);
    if (!events) throw CLI::ValidationError("--events", "cannot write " + o.events_path);
  }
  const SimRunResult r = run_simulated_line(o, !o.json && isatty(STDERR_FILENO));
  for (const auto& p : r.judged) events << event_json(p).dump() << '\n';
  const RunTable total = sum_tables(r.tables);
  if (o.json) {
    nlohmann::json j;
    j["seed"] = o.seed;
    j["virtual_time"] = !o.real_time;
    for (const auto& t : r.tables) j["products"][t.product] = to_json(t);
    j["total"] = to_json(total);
    j["elapsed_s"] = r.elapsed_s;
    std::cout << j.dump(2) << '\n';
  } else {
    std::cout << format_tables(r.tables);
    std::cout << fmt::format("elapsed {:.1f} s ({} time), seed {}\n", r.elapsed_s,
                             o.real_time ? "real" : "virtual", o.seed);
  }
  return total.all_right() ? 0 : 3;
}

}  // namespace

void add_run_command(CLI::App& cli) {
  auto opts = std::make_shared<SimRunOptions>();
  auto* run = cli.add_subcommand("run", "run the cell on the simulated line (the default job)");
  run->add_option("--product", opts->product, "product to run: can, gear or both (cans, then gears)")
      ->check(CLI::IsMember({"can", "gear", "both"}))->capture_default_str();
  run->add_option("--parts", opts->parts, "parts per product")->check(CLI::Range(1, 1000000))->capture_default_str();
  run->add_option("--speed", opts->speed_mm_s, "belt speed, mm/s (the seed's line: 40)")->check(CLI::Range(1.0, 5000.0))->capture_default_str();
  run->add_option("--defect-rate", opts->defect_rate, "fraction of defective parts")->check(CLI::Range(0.0, 1.0))->capture_default_str();
  run->add_option("--seed", opts->seed, "random seed: the same seed gives the same table")->capture_default_str();
  run->add_option("--fps", opts->frame_rate_hz,
                  "camera frame rate, Hz; 0 = auto: at least 4 whole views of every part, never below 10 Hz "
                  "(40 mm/s: 10 Hz; 2000 mm/s: 55 Hz for cans, 42 Hz for gears); refused below one whole view of every part "
                  "where it is inspected (400 mm/s: 3.6 Hz for cans)")->capture_default_str();
  run->add_option("--px-per-mm", opts->px_per_mm, "camera scale on the belt")->check(CLI::Range(1.0, 20.0))->capture_default_str();
  run->add_option("--width", opts->width, "image width, px")->check(CLI::Range(64, 4096))->capture_default_str();
  run->add_option("--height", opts->height, "image height, px")->check(CLI::Range(64, 4096))->capture_default_str();
  run->add_option("--noise", opts->noise_sigma, "sensor noise sigma, gray levels")->check(CLI::Range(0.0, 30.0))->capture_default_str();
  run->add_flag("--motion-blur", opts->motion_blur, "blur each frame by belt speed x exposure");
  run->add_option("--exposure-us", opts->exposure_us, "exposure time, us (motion blur length)")->capture_default_str();
  run->add_option("--arm-x", opts->arm_x_mm, "reject arm position downstream of the optical axis, mm")->capture_default_str();
  run->add_option("--arm-latency-ms", opts->arm_latency_ms, "reject arm latency, ms")->capture_default_str();
  run->add_flag("--real-time", opts->real_time, "run on the wall clock instead of virtual time");
  run->add_option("--cpu", opts->frame_loop_cpu,
                  "run the frame loop (detect, inspect, decide) pinned to this CPU; default: unpinned")
      ->check(CLI::Range(0, 4095));
  run->add_flag("--json", opts->json, "print the table as one JSON object (keys in README)");
  run->add_option("--events", opts->events_path, "write one JSON line per part to FILE");
  run->add_option("--modbus", opts->modbus_port,
                  "serve the PLC register map (docs/modbus-register-map.md) on this TCP port; 0 = any free "
                  "port (printed on stderr); a real line uses 502")->check(CLI::Range(0, 65535));
  run->add_option("--modbus-bind", opts->modbus_bind, "address the Modbus server binds")->capture_default_str();
  run->add_option("--linger-s", opts->linger_s, "keep serving the final state (--modbus, --control) this many seconds after the run")
      ->check(CLI::Range(0.0, 3600.0))->capture_default_str();
  run->add_option("--plc-watchdog-ms", opts->plc_watchdog_ms,
                  "with --modbus: when the PLC's heartbeat (holding 2) stops this long, every part is rejected "
                  "(safe state, fault code 1) until it beats again; 0 = off")->check(CLI::Range(0.0, 600000.0))->capture_default_str();
  run->add_option("--recipes", opts->recipes_dir, "recipe library folder")->capture_default_str();
  run->add_option("--can-recipe", opts->can_recipe, "recipe for the cans")->capture_default_str();
  run->add_option("--gear-recipe", opts->gear_recipe, "recipe for the gears")->capture_default_str();
  run->add_option("--control", opts->control_path,
                  "serve the operator's control channel on this Unix socket (mode 0660): `cell recipe switch "
                  "NAME|NUMBER --control PATH` and `cell recipe active --control PATH`");
  run->add_option("--db", opts->db_path, "record every verdict and the counters in this SQLite file (durable)");
  auto io_path = std::make_shared<std::string>();
  run->add_option("--io", *io_path,
                  "field I/O file (YAML): reject output, confirm input, encoder (README \"Field I/O\", "
                  "config/field-io.example.yaml); default: the simulator's twins");
  auto calibration_path = std::make_shared<std::string>();
  run->add_option("--calibration", *calibration_path,
                  "calibration file (YAML, written by `cell calibrate`, docs/calibration.md): the belt frame, "
                  "lens and reject arm the cell works with; refused when its residuals exceed the stated "
                  "limits; default: the simulated camera's ideal frame and the arm options");
  run->footer("Exit status: 0 when every part was judged right against the simulator's truth and the arm struck\n"
              "every rejected part within the strike tolerance and nothing else, 3 otherwise;\n"
              "2 when a file (recipe, --io, --calibration), an --fps too low for the belt speed or a --cpu\n"
              "this process may not run on is refused.");
  run->callback([opts, io_path, calibration_path] {
    if (!io_path->empty()) {
      auto io = load_field_io(*io_path);
      if (!io) throw std::runtime_error(io.error().message());
      opts->field_io = io.value();
    }
    if (!calibration_path->empty()) {
      auto cal = calibration::load_calibration(*calibration_path);
      if (!cal) throw std::runtime_error(cal.error().message());
      opts->calibration = cal.value();
    }
    // Frames too far apart for the belt's speed never show some parts whole: they would be rejected
    // uninspected, and a part seen only once not judged at all (a defective one passes). That is a
    // misconfigured camera, refused before the line starts.
    if (const double needed = min_whole_view_frame_rate_hz(*opts); opts->frame_rate_hz > 0 && opts->frame_rate_hz < needed)
      throw std::runtime_error(fmt::format("--fps {:g}: at {:g} mm/s the camera needs at least {:.2f} Hz to see every "
                                           "part whole once where it is inspected", opts->frame_rate_hz,
                                           opts->speed_mm_s, needed));
    const int rc = run_and_report(*opts);
    if (rc != 0) throw CLI::RuntimeError(rc);
  });
}

}  // namespace cell::app
