#include "cell/app/sim_run.hpp"

#include <pthread.h>
#include <sched.h>

#include <string>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <functional>
#include <memory>
#include <stdexcept>
#include <thread>

#include "cell/line/bounded_queue.hpp"
#include "cell/line/cell_loop.hpp"
#include "cell/services/event_store.hpp"
#include "cell/services/plc_link.hpp"
#include "cell/services/recipe_control.hpp"
#include "recipes/library.hpp"
#include "cell/sim/twins.hpp"

namespace cell::app {

// The line and its services, as the commands and the composition root speak of them.
using namespace cell::line;
using namespace cell::services;
namespace {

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
                 static_cast<unsigned long long>(c.parts), total_, static_cast<double>(c.frames) / std::max(s, 1e-9),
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

// The recipe the operator would select for this product, from the library. A recipe that does
// not load stops the run with the loader's message (file, key, line, expectation).
recipes::Recipe load_recipe_for(const SimRunOptions& o, sim::Product product) {
  const std::string& name = product == sim::Product::can ? o.can_recipe : o.gear_recipe;
  recipes::RecipeLibrary library(o.recipes_dir);
  auto r = library.load_by_name(name);
  if (!r) throw std::runtime_error("recipe " + name + ": " + r.error().message());
  return std::move(r).value();
}

// Real time: acquisition, processing and actuation each on their own thread, as on a real line.
// Frames pass through a short bounded queue; rejects fire at their absolute times.
// Keeps the calling thread on one CPU while it lives, then gives it back its former CPUs. Threads
// the calling thread starts meanwhile inherit the pin, so start them first.
class PinnedThread {
 public:
  // cpu < 0: leaves the thread alone. run_simulated_line has refused a CPU the process may not use.
  explicit PinnedThread(int cpu) {
    if (cpu < 0) return;
    cpu_set_t one;
    CPU_ZERO(&one);
    CPU_SET(cpu, &one);
    if (pthread_getaffinity_np(pthread_self(), sizeof(before_), &before_) != 0 ||
        pthread_setaffinity_np(pthread_self(), sizeof(one), &one) != 0)
      throw std::runtime_error("--cpu " + std::to_string(cpu) + ": cannot pin the frame loop");
    pinned_ = true;
  }
  ~PinnedThread() {
    if (pinned_) pthread_setaffinity_np(pthread_self(), sizeof(before_), &before_);
  }
  PinnedThread(const PinnedThread&) = delete;
  PinnedThread& operator=(const PinnedThread&) = delete;

 private:
  cpu_set_t before_{};
  bool pinned_ = false;
};

void run_threaded(CellLoop& loop, Progress& progress, const std::function<void()>& each_cycle, int frame_loop_cpu) {
  struct Grab {
    plc_io::IoStatus status;
    camera::Frame frame;
  };
  BoundedQueue<Grab> frames(4);
  loop.start_actuation();
  std::thread acquisition([&] {
    for (;;) {
      Grab g;
      g.status = loop.acquire(g.frame);
      if (g.status.code == plc_io::IoCode::end_of_stream) break;
      frames.push(std::move(g));
    }
    frames.close();
  });
  const PinnedThread pin(frame_loop_cpu);  // the frame loop only: acquisition and actuation already run
  std::size_t dropped_seen = 0;
  while (auto g = frames.pop()) {
    if (const std::size_t dropped = frames.dropped(); dropped != dropped_seen) {
      loop.note_frames_dropped(dropped - dropped_seen);
      dropped_seen = dropped;
    }
    loop.handle(g->status, g->frame);
    each_cycle();
    progress.update(loop.counters());
  }
  acquisition.join();
}

// The belt frame the cell works in: the calibration's, else the simulated camera's own (its
// scale, and the optical axis at the image centre).
calibration::BeltFrame belt_frame_of(const SimRunOptions& o) {
  if (o.calibration && o.calibration->belt_frame.present) return o.calibration->belt_frame.frame;
  calibration::BeltFrame f;
  f.px_per_mm = o.px_per_mm;
  f.axis_x_px = o.width / 2.0;
  f.axis_y_px = o.height / 2.0;
  return f;
}

sim::LineConfig line_config(const SimRunOptions& o, sim::Product product, std::uint64_t seed) {
  sim::LineConfig c;
  c.product = product;
  c.parts = o.parts;
  c.defect_rate = o.defect_rate;
  c.belt_speed_mm_s = o.speed_mm_s;
  c.speed_changes = o.speed_changes;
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

LoopConfig loop_config(const SimRunOptions& o, const sim::LineConfig& line, sim::Product product) {
  LoopConfig c;
  c.frame = belt_frame_of(o);
  c.tracker.view_exit_x_mm = sim::field_of_view_x_mm(line) / 2.0;
  // Association gate: well under the spacing of two parts, well over a box-centre's wobble.
  c.tracker.gate_mm = std::max(5.0, 0.35 * sim::nominal_size(product).along_mm);
  // Trigger half way between where a part is first wholly in view and the optical axis: at the
  // highest speed the auto frame rate still gives a whole view past it.
  const double whole_from_x = -(sim::field_of_view_x_mm(line) - sim::nominal_size(product).along_mm) / 2.0;
  c.inspect_from_x_mm = whole_from_x / 2.0;
  // Past the trigger a part is wholly in view until its centre is this far downstream: frames
  // further apart than that stretch may let a part cross unseen.
  c.whole_view_window_mm = -whole_from_x - c.inspect_from_x_mm;
  c.reject.arm_x_mm = o.arm_x_mm;
  c.reject.latency_ms = o.arm_latency_ms;  // calibrated: the cell knows its arm's latency
  if (o.calibration) {
    c.lens = o.calibration->intrinsics;
    if (o.calibration->reject.present) {
      c.reject.arm_x_mm = o.calibration->reject.arm_x_mm;
      c.reject.latency_ms = o.calibration->reject.latency_ms;
    }
  }
  return c;
}

struct BatchResult {
  RunTable table;
  std::vector<JudgedPart> judged;
};

BatchResult run_batch(const SimRunOptions& o, sim::Product product, std::uint64_t seed, bool show,
                      EventStore* store, PlcLink* plc, bool last_batch, RecipeSwitcher& switcher,
                      ControlServer* control) {
  const sim::LineConfig lc = line_config(o, product, seed);
  sim::Line line(lc);
  std::unique_ptr<plc_io::Clock> clock;
  plc_io::SteadyClock* wall_clock = nullptr;
  if (o.real_time) {
    clock = std::make_unique<plc_io::SteadyClock>();
    wall_clock = static_cast<plc_io::SteadyClock*>(clock.get());
  } else {
    clock = std::make_unique<plc_io::VirtualClock>();
  }
  sim::SimCamera camera(line, *clock, o.faults, sim::SimCameraTiming{.render_ahead = o.real_time});
  FieldDevices field(o.field_io, line, *clock, o.faults);
  if (const auto st = camera.open(); !st.ok()) throw std::runtime_error(camera.name() + ": " + st.message);
  if (const auto st = field.open(); !st.ok()) throw std::runtime_error(st.message);
  LoopConfig config = loop_config(o, lc, product);
  apply_field_io(o.field_io, config);
  std::vector<PartEvent> events;
  const recipes::Recipe recipe = load_recipe_for(o, product);
  switcher.started(recipe);
  // The verdict is on disk before anything else hears of it, under the recipe that judged it.
  auto sink = [&](const PartEvent& e) {
    switcher.note_verdict(e.sequence);
    if (store) store->record(e, switcher.active_name());
    if (plc) plc->add_result(e);
    events.push_back(e);
  };
  CellLoop loop({camera, field.belt(), field.reject(), *clock, field.confirm()}, Inspector(recipe, config.frame),
                config, sink);

  // Without an encoder the PLC may tell the cell the belt's speed; the cell publishes the speed it
  // works with either way.
  if (plc) {
    plc_io::ConfiguredSpeedBelt* configured = field.configured_speed();
    plc->on_belt_speed(configured ? PlcLink::BeltSpeedSink([configured, &clock](double v) {
      configured->set_speed(clock->now(), v);
    }) : nullptr);
  }
  Progress progress(show, sim::to_string(product), o.parts);
  auto each_cycle = [&] {
    if (plc) plc->cycle(loop, loop.belt_speed_mm_s(), true);
    if (control) control->service(loop);
    if (o.each_cycle) o.each_cycle(loop);
  };
  if (o.real_time) {
    // The belt starts now, not when the recipes began to load: the line's time 0 is the run's.
    wall_clock->restart();
    run_threaded(loop, progress, each_cycle, o.frame_loop_cpu);
  } else {
    // Virtual time moves only with the loop, so one thread steps acquisition, processing and
    // actuation in order; every reject still fires at its own instant.
    const PinnedThread pin(o.frame_loop_cpu);
    while (loop.cycle()) {
      each_cycle();
      progress.update(loop.counters());
    }
  }
  loop.finish();
  progress.done();
  const Counters at_end = loop.counters();  // the run's table, whatever the PLC does afterwards
  if (plc) plc->cycle(loop, loop.belt_speed_mm_s(), false);
  // The final state stays readable, and the PLC's commands and the operator's requests answered,
  // a while after the run.
  if (plc || control) {
    for (auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(last_batch ? o.linger_s : 0.0);
         std::chrono::steady_clock::now() < until;) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      if (plc) plc->cycle(loop, loop.belt_speed_mm_s(), false);
      if (control) control->service(loop);
    }
  }
  if (plc) {
    plc->carry_over(loop);
    plc->on_belt_speed(nullptr);  // the belt source goes with this batch
  }
  field.close();
  camera.close();

  BatchResult r;
  r.table = score_run(line, events, at_end, &r.judged, config.strike_tolerance_mm);
  r.table.timing = loop.timing();
  return r;
}

std::vector<sim::Product> products_of(const SimRunOptions& o) {
  std::vector<sim::Product> products;
  if (o.product != "gear") products.push_back(sim::Product::can);
  if (o.product != "can") products.push_back(sim::Product::gear);
  return products;
}

}  // namespace

bool may_run_on_cpu(int cpu) {
  cpu_set_t allowed;
  CPU_ZERO(&allowed);
  return cpu >= 0 && cpu < CPU_SETSIZE && sched_getaffinity(0, sizeof(allowed), &allowed) == 0 && CPU_ISSET(cpu, &allowed);
}

double min_whole_view_frame_rate_hz(const SimRunOptions& o) {
  double needed = 0.0;
  for (const sim::Product product : products_of(o)) {
    const sim::LineConfig lc = line_config(o, product, o.seed);
    // A part's centre is wholly in view up to half the free travel downstream of the axis, and is
    // inspected from the trigger on: one frame at least must fall in between.
    const double zone_mm = loop_config(o, lc, product).whole_view_window_mm;
    needed = std::max(needed, o.speed_mm_s / std::max(zone_mm, 1.0));
  }
  return needed;
}

SimRunResult run_simulated_line(const SimRunOptions& o, bool show_progress) {
  // Refused before the line, the PLC link or the control channel start.
  if (o.frame_loop_cpu >= 0 && !may_run_on_cpu(o.frame_loop_cpu))
    throw std::runtime_error("--cpu " + std::to_string(o.frame_loop_cpu) + ": not one of the CPUs this process may run on");
  const std::vector<sim::Product> products = products_of(o);
  const auto started = std::chrono::steady_clock::now();
  SimRunResult result;
  std::unique_ptr<EventStore> store;
  if (!o.db_path.empty()) store = std::make_unique<EventStore>(o.db_path);
  // One switching path for the PLC and the operator's control channel.
  RecipeSwitcher switcher(o.recipes_dir, belt_frame_of(o));
  std::unique_ptr<ControlServer> control;
  if (!o.control_path.empty()) {
    ControlConfig cc;
    cc.socket_path = o.control_path;
    control = std::make_unique<ControlServer>(cc, [&switcher](const std::string& request) {
      return decide_control_request(switcher, request);
    });
    const auto st = control->start();
    if (!st.ok()) throw std::runtime_error("control channel: " + st.message);
    std::fprintf(stderr, "control: listening on %s\n", o.control_path.c_str());
  }
  std::unique_ptr<PlcLink> plc;
  plc_io::SteadyClock plc_clock;
  if (o.modbus_port >= 0) {
    plc_io::ModbusServerConfig mc;
    mc.bind_address = o.modbus_bind;
    mc.port = static_cast<std::uint16_t>(o.modbus_port);
    mc.map.plc_watchdog_ns = plc_io::ns_from_ms(o.plc_watchdog_ms);
    plc = std::make_unique<PlcLink>(mc, plc_clock);
    // The PLC selects a recipe by number from the library; the loop takes it between frames.
    plc->on_recipe_change([&switcher](CellLoop& loop, int number) -> std::optional<std::string> {
      const SwitchOutcome s = switcher.switch_to(loop, std::to_string(number), "plc");
      return s.switched ? std::nullopt : std::optional<std::string>(s.why);
    });
    const auto st = plc->start();
    if (!st.ok()) throw std::runtime_error("modbus server: " + st.message);
    std::fprintf(stderr, "modbus: serving on %s:%u\n", o.modbus_bind.c_str(), static_cast<unsigned>(plc->port()));
  }
  for (std::size_t i = 0; i < products.size(); ++i) {
    BatchResult b = run_batch(o, products[i], o.seed + i, show_progress, store.get(), plc.get(),
                              i + 1 == products.size(), switcher, control.get());
    result.judged.insert(result.judged.end(), b.judged.begin(), b.judged.end());
    result.tables.push_back(b.table);
  }
  result.elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  return result;
}

}  // namespace cell::app
