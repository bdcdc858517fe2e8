// `cell run`: the simulated line (default) through the same loop a real line uses.
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <thread>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "cell/app/cell_loop.hpp"
#include "cell/app/commands.hpp"
#include "cell/app/sim_recipe.hpp"
#include "cell/app/sim_report.hpp"
#include "cell/sim/twins.hpp"

namespace cell::app {
namespace {

struct RunOptions {
  std::string product = "both";
  int parts = 100;
  double speed_mm_s = 40.0;
  double defect_rate = 0.25;
  std::uint64_t seed = 1;
  double frame_rate_hz = 0.0;
  double px_per_mm = 3.0;
  int width = 640;
  int height = 480;
  double noise_sigma = 2.0;
  bool motion_blur = false;
  double exposure_us = 100.0;
  double arm_x_mm = 300.0;
  double arm_latency_ms = 15.0;
  bool real_time = false;
  bool json = false;
  std::string events_path;
};

class Progress {
 public:
  Progress(bool enabled, std::string label, int total)
      : enabled_(enabled), label_(std::move(label)), total_(total), start_(clock::now()) {}
  void update(const Counters& c) {
    if (!enabled_) return;
    const auto now = clock::now();
    if (now - last_ < std::chrono::milliseconds(250)) return;
    last_ = now;
    const double s = std::chrono::duration<double>(now - start_).count();
    std::fprintf(stderr, "\r%s: %llu/%d parts, %.0f frames/s, %llu rejected   ", label_.c_str(),
                 static_cast<unsigned long long>(c.parts), total_, c.frames / std::max(s, 1e-9),
                 static_cast<unsigned long long>(c.rejected));
  }
  void done() {
    if (enabled_) std::fprintf(stderr, "\r%*s\r", 72, "");
  }

 private:
  using clock = std::chrono::steady_clock;
  bool enabled_;
  std::string label_;
  int total_;
  clock::time_point start_, last_{};
};

sim::LineConfig line_config(const RunOptions& o, sim::Product product, std::uint64_t seed) {
  sim::LineConfig c;
  c.product = product;
  c.parts = o.parts;
  c.defect_rate = o.defect_rate;
  c.belt_speed_mm_s = o.speed_mm_s;
  c.width_px = o.width;
  c.height_px = o.height;
  c.px_per_mm = o.px_per_mm;
  c.frame_rate_hz = o.frame_rate_hz;
  c.noise_sigma = o.noise_sigma;
  c.motion_blur = o.motion_blur;
  c.exposure_us = o.exposure_us;
  c.arm_x_mm = o.arm_x_mm;
  c.arm_latency_ms = o.arm_latency_ms;
  c.seed = seed;
  return c;
}

LoopConfig loop_config(const RunOptions& o, const sim::LineConfig& line) {
  LoopConfig c;
  c.frame.px_per_mm = line.px_per_mm;
  c.frame.axis_x_px = line.width_px / 2.0;
  c.frame.axis_y_px = line.height_px / 2.0;
  c.tracker.view_exit_x_mm = sim::field_of_view_x_mm(line) / 2.0;
  c.reject.arm_x_mm = o.arm_x_mm;
  c.reject.latency_ms = o.arm_latency_ms;  // calibrated: the cell knows its arm's latency
  return c;
}

struct BatchResult {
  RunTable table;
  std::vector<JudgedPart> judged;
};

BatchResult run_batch(const RunOptions& o, sim::Product product, std::uint64_t seed, bool show) {
  const sim::LineConfig lc = line_config(o, product, seed);
  sim::Line line(lc);
  std::unique_ptr<plc_io::Clock> clock;
  if (o.real_time) {
    clock = std::make_unique<plc_io::SteadyClock>();
  } else {
    clock = std::make_unique<plc_io::VirtualClock>();
  }
  sim::SimCamera camera(line, *clock);
  sim::SimBelt belt(line);
  sim::SimRejectArm arm(line);
  for (plc_io::Device* d : std::initializer_list<plc_io::Device*>{&camera, &belt, &arm}) {
    const auto st = d->open();
    if (!st.ok()) throw std::runtime_error(d->name() + ": " + st.message);
  }
  const LoopConfig config = loop_config(o, lc);
  std::vector<PartEvent> events;
  CellLoop loop({camera, belt, arm, *clock}, Inspector(minimal_sim_recipe(product, lc.px_per_mm), config.frame),
                config, [&](const PartEvent& e) { events.push_back(e); });

  // Real time: the actuation thread fires rejects at their absolute times while frames are
  // processed. Virtual time: the loop fires them between frames (time moves only with the loop).
  std::atomic<bool> running{true};
  std::thread actuation;
  if (o.real_time) {
    actuation = std::thread([&] {
      while (running) {
        loop.service_actuation(clock->now() + plc_io::ns_from_ms(2));
        clock->sleep_until(clock->now() + plc_io::ns_from_ms(0.5));
      }
    });
  }
  Progress progress(show, sim::to_string(product), o.parts);
  while (loop.cycle()) progress.update(loop.counters());
  running = false;
  if (actuation.joinable()) actuation.join();
  loop.finish();
  progress.done();
  for (plc_io::Device* d : std::initializer_list<plc_io::Device*>{&camera, &belt, &arm}) d->close();

  BatchResult r;
  r.table = score_run(line, events, loop.counters(), &r.judged);
  return r;
}

int run_simulated_line(const RunOptions& o) {
  std::vector<sim::Product> products;
  if (o.product != "gear") products.push_back(sim::Product::can);
  if (o.product != "can") products.push_back(sim::Product::gear);
  const bool show = !o.json && isatty(STDERR_FILENO);
  std::ofstream events;
  if (!o.events_path.empty()) {
    events.open(o.events_path, std::ios::trunc);
    if (!events) throw std::runtime_error("cannot write events file " + o.events_path);
  }
  const auto started = std::chrono::steady_clock::now();
  std::vector<RunTable> tables;
  for (std::size_t i = 0; i < products.size(); ++i) {
    BatchResult b = run_batch(o, products[i], o.seed + i, show);
    for (const auto& p : b.judged) events << event_json(p).dump() << '\n';
    tables.push_back(b.table);
  }
  const double elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  const RunTable total = sum_tables(tables);
  if (o.json) {
    nlohmann::json j;
    j["seed"] = o.seed;
    j["virtual_time"] = !o.real_time;
    for (const auto& t : tables) j["products"][t.product] = to_json(t);
    j["total"] = to_json(total);
    j["elapsed_s"] = elapsed_s;
    std::cout << j.dump(2) << '\n';
  } else {
    std::cout << format_tables(tables);
    std::cout << fmt::format("elapsed {:.1f} s ({} time), seed {}\n", elapsed_s,
                             o.real_time ? "real" : "virtual", o.seed);
  }
  const bool perfect = total.escapes == 0 && total.false_rejects == 0 && total.never_judged == 0;
  return perfect ? 0 : 3;
}

}  // namespace

void add_run_command(CLI::App& cli) {
  auto opts = std::make_shared<RunOptions>();
  auto* run = cli.add_subcommand("run", "run the cell on the simulated line (the default job)");
  run->add_option("--product", opts->product, "product to run: can, gear or both (cans, then gears)")
      ->check(CLI::IsMember({"can", "gear", "both"}))->capture_default_str();
  run->add_option("--parts", opts->parts, "parts per product")->check(CLI::Range(1, 1000000))->capture_default_str();
  run->add_option("--speed", opts->speed_mm_s, "belt speed, mm/s (the seed's line: 40)")->check(CLI::Range(1.0, 5000.0))->capture_default_str();
  run->add_option("--defect-rate", opts->defect_rate, "fraction of defective parts")->check(CLI::Range(0.0, 1.0))->capture_default_str();
  run->add_option("--seed", opts->seed, "random seed: the same seed gives the same table")->capture_default_str();
  run->add_option("--fps", opts->frame_rate_hz,
                  "camera frame rate, Hz; 0 = auto: at least 4 whole views of every part, never below 10 Hz "
                  "(40 mm/s: 10 Hz; 2000 mm/s: 55 Hz for cans, 42 Hz for gears)")->capture_default_str();
  run->add_option("--px-per-mm", opts->px_per_mm, "camera scale on the belt")->check(CLI::Range(1.0, 20.0))->capture_default_str();
  run->add_option("--width", opts->width, "image width, px")->check(CLI::Range(64, 4096))->capture_default_str();
  run->add_option("--height", opts->height, "image height, px")->check(CLI::Range(64, 4096))->capture_default_str();
  run->add_option("--noise", opts->noise_sigma, "sensor noise sigma, gray levels")->check(CLI::Range(0.0, 30.0))->capture_default_str();
  run->add_flag("--motion-blur", opts->motion_blur, "blur each frame by belt speed x exposure");
  run->add_option("--exposure-us", opts->exposure_us, "exposure time, us (motion blur length)")->capture_default_str();
  run->add_option("--arm-x", opts->arm_x_mm, "reject arm position downstream of the optical axis, mm")->capture_default_str();
  run->add_option("--arm-latency-ms", opts->arm_latency_ms, "reject arm latency, ms")->capture_default_str();
  run->add_flag("--real-time", opts->real_time, "run on the wall clock instead of virtual time");
  run->add_flag("--json", opts->json, "print the table as one JSON object (keys in README)");
  run->add_option("--events", opts->events_path, "write one JSON line per part to FILE");
  run->callback([opts] {
    const int rc = run_simulated_line(*opts);
    if (rc != 0) throw CLI::RuntimeError(rc);
  });
}

}  // namespace cell::app
