#include "cell/app/composition.hpp"

#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <thread>

#include <fmt/format.h>

#include "cell/app/field_io.hpp"
#include "head_devices.hpp"
#include "cell/app/head_recording.hpp"
#include "recording_camera.hpp"
#include "cell/line/bounded_queue.hpp"
#include "cell/line/realtime_thread.hpp"
#include "cell/services/control_channel.hpp"
#include "cell/services/line_records.hpp"
#include "cell/services/live_feed.hpp"
#include "cell/services/loop_mailbox.hpp"
#include "cell/services/mqtt_publisher.hpp"
#include "cell/services/plc_link.hpp"
#include "cell/services/recipe_control.hpp"
#include "cell/services/records_view.hpp"
#include "cell/services/systemd_notify.hpp"
#include "cell/services/web_server.hpp"
#include "cell/sim/scoring.hpp"
#include "plc_io/log.hpp"
#include "recipes/library.hpp"

namespace cell::app {
namespace {

using line::CellLoop;
using line::Counters;
using line::LoopConfig;
using line::PartEvent;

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
    const std::string of = total_ > 0 ? fmt::format("/{}", total_) : "";
    std::fprintf(stderr, "\r%s: %llu%s parts, %.0f frames/s, %llu rejected   ", label_.c_str(),
                 static_cast<unsigned long long>(c.parts), of.c_str(), static_cast<double>(c.frames) / std::max(s, 1e-9),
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

// Keeps the calling thread on one CPU while it lives, then gives it back its former CPUs. Threads
// the calling thread starts meanwhile inherit the pin, so start them first.
class PinnedThread {
 public:
  // cpu < 0: leaves the thread alone. run_line has refused a CPU the process may not use.
  explicit PinnedThread(int cpu) {
    if (cpu < 0) return;
    cpu_set_t one;
    CPU_ZERO(&one);
    CPU_SET(cpu, &one);
    if (pthread_getaffinity_np(pthread_self(), sizeof(before_), &before_) != 0 ||
        pthread_setaffinity_np(pthread_self(), sizeof(one), &one) != 0)
      throw std::runtime_error("loop.cpu " + std::to_string(cpu) + ": cannot pin the frame loop");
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

bool stop_asked(const RunHooks& h) { return h.stop != nullptr && h.stop->load(); }

// Under virtual time the camera's wait for its next exposure moves the clock, and the clock never
// goes back: the rejects due before that exposure must fire first, each at its own instant (a gap
// in the frames, a camera fault, would otherwise carry the clock past them and fire them late).
class ActuationFirstClock final : public plc_io::Clock {
 public:
  explicit ActuationFirstClock(plc_io::Clock& inner) : inner_(inner) {}
  plc_io::TimeNs now() const override { return inner_.now(); }
  void sleep_until(plc_io::TimeNs deadline) override {
    if (before_sleep) before_sleep(deadline);
    inner_.sleep_until(deadline);
  }
  std::function<void(plc_io::TimeNs)> before_sleep;

 private:
  plc_io::Clock& inner_;
};

// Real time: acquisition, processing and actuation each on their own thread, as on a real line.
// Frames pass through a short bounded queue; rejects fire at their absolute times.
void run_threaded(CellLoop& loop, Progress& progress, const std::function<void()>& each_cycle, int frame_loop_cpu,
                  int realtime_priority, const RunHooks& hooks) {
  struct Grab {
    plc_io::IoStatus status;
    camera::Frame frame;
    plc_io::TimeNs returned_at = 0;
  };
  // First, so that a priority the system refuses stops the run before anything starts.
  const line::RealtimeThread realtime(realtime_priority);
  line::BoundedQueue<Grab> frames(4);
  loop.start_actuation();
  std::thread acquisition([&] {
    // The frame thread was granted this priority: so is its camera thread (it renders the simulated
    // line's frames, and a live camera's thread only waits for its driver).
    std::optional<line::RealtimeThread> camera_realtime;
    try {
      camera_realtime.emplace(realtime_priority);
    } catch (const std::exception& e) {
      plc_io::logger("line")->warn("camera thread at normal priority: {}", e.what());
    }
    while (!stop_asked(hooks)) {
      Grab g;
      g.status = loop.acquire(g.frame, g.returned_at);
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
    loop.handle(g->status, g->frame, g->returned_at);
    each_cycle();
    progress.update(loop.counters());
  }
  acquisition.join();
}

sim::Product product_named(const std::string& name) { return name == "can" ? sim::Product::can : sim::Product::gear; }

// The simulated line of one product batch, as the line file describes it.
sim::LineConfig sim_line_config(const LineConfig& c, sim::Product product, std::uint64_t seed, const RunHooks& hooks) {
  sim::LineConfig s;
  s.product = product;
  s.parts = c.sim.parts;
  s.defect_rate = c.sim.defect_rate;
  s.belt_speed_mm_s = c.sim.speed_mm_s;
  s.speed_changes = hooks.speed_changes;
  s.width_px = c.width_px;
  s.height_px = c.height_px;
  s.px_per_mm = c.px_per_mm;
  s.frame_rate_hz = c.frame_rate_hz;
  s.noise_sigma = c.sim.noise_sigma;
  s.motion_blur = c.sim.motion_blur;
  s.exposure_us = c.sim.exposure_us;
  s.arm_x_mm = c.arm_x_mm;
  s.arm_latency_ms = c.sim.arm_latency_ms;
  s.gap_min_mm = c.sim.gap_min_mm;
  s.gap_max_mm = c.sim.gap_max_mm;
  s.seed = seed;
  return s;
}

// The belt frame the cell works in: the calibration's, else the ideal frame at px_per_mm with the
// optical axis where the file puts it (the image centre by default).
calibration::BeltFrame belt_frame_of(const LineConfig& c, cv::Size image) {
  if (c.calibration && c.calibration->belt_frame.present) return c.calibration->belt_frame.frame;
  calibration::BeltFrame f;
  f.px_per_mm = c.px_per_mm;
  f.axis_x_px = c.axis_x_px.value_or(image.width / 2.0);
  f.axis_y_px = c.axis_y_px.value_or(image.height / 2.0);
  return f;
}

// Where parts are inspected: the trigger, the view's exit, and the stretch past the trigger where
// a part of `along_mm` is wholly in view. The view spans the image at the belt frame's scale.
struct Zone {
  double trigger_x_mm = 0, exit_x_mm = 0, whole_view_window_mm = 0;
};

Zone zone_of(const LineConfig& c, const calibration::BeltFrame& frame, cv::Size image, double along_mm) {
  const double left_mm = (0 - frame.axis_x_px) / frame.px_per_mm, right_mm = (image.width - frame.axis_x_px) / frame.px_per_mm;
  Zone z;
  z.exit_x_mm = c.exit_x_mm.value_or(right_mm);
  const double whole_from_x = left_mm + along_mm / 2.0, whole_to_x = std::min(right_mm, z.exit_x_mm) - along_mm / 2.0;
  // Trigger half way between where a part is first wholly in view and the optical axis: at the
  // highest speed the auto frame rate still gives a whole view past it.
  z.trigger_x_mm = c.trigger_x_mm.value_or(whole_from_x / 2.0);
  z.whole_view_window_mm = whole_to_x - z.trigger_x_mm;
  return z;
}

recipes::Recipe load_recipe(const LineConfig& c, const std::string& which) {
  recipes::RecipeLibrary library(c.recipe_library);
  const bool number = !which.empty() && std::all_of(which.begin(), which.end(), [](char ch) { return ch >= '0' && ch <= '9'; });
  auto r = number ? library.load_by_number(std::stoi(which)) : library.load_by_name(which);
  if (!r) throw std::runtime_error("recipe " + which + ": " + r.error().message());
  return std::move(r).value();
}

LoopConfig loop_config(const LineConfig& c, const calibration::BeltFrame& frame, cv::Size image, double along_mm) {
  LoopConfig l;
  l.frame = frame;
  const Zone z = zone_of(c, frame, image, along_mm);
  l.tracker.view_exit_x_mm = z.exit_x_mm;
  // Association gate: well under the spacing of two parts, well over a box-centre's wobble.
  l.tracker.gate_mm = std::max(5.0, 0.35 * along_mm);
  l.inspect_from_x_mm = z.trigger_x_mm;
  l.whole_view_window_mm = z.whole_view_window_mm;
  l.reject.arm_x_mm = c.arm_x_mm;
  l.reject.latency_ms = c.arm_latency_ms;  // calibrated: the cell knows its arm's latency
  l.strike_tolerance_mm = c.strike_tolerance_mm;
  l.aim_budget_mm = c.aim_budget_mm;
  l.max_frame_lag_ns = plc_io::ns_from_ms(c.max_frame_lag_ms);
  l.frame_timeout = plc_io::ns_from_ms(c.frame_timeout_ms);  // 0: three frame periods
  if (c.calibration) {
    l.lens = c.calibration->intrinsics;
    if (c.calibration->reject.present) {
      l.reject.arm_x_mm = c.calibration->reject.arm_x_mm;
      l.reject.latency_ms = c.calibration->reject.latency_ms;
    }
  }
  l.reject.pulse_ms = c.field_io.pulse_ms;
  l.confirm_window_ns = plc_io::ns_from_ms(c.field_io.confirm_window_ms);
  l.head_home = c.head.aim.home;
  if (c.head.kind != HeadKind::none && c.head.aim.arrangement == tracking::Arrangement::inspection_on_head &&
      c.head.track_away)
    l.head_geometry = head_geometry_of(c);  // frames taken away are placed through the head's pose
  l.head_home_tolerance_deg = c.head.home_tolerance_deg;
  // From a part's first whole view to its last: a part upstream of the view at one frame at home
  // and past its last whole view at the next crossed the zone unseen.
  const double left_mm = -frame.axis_x_px / frame.px_per_mm;
  l.head_away_window_mm = z.whole_view_window_mm + z.trigger_x_mm - (left_mm + along_mm / 2.0);
  return l;
}

// The services that outlive one batch: the records, the operator's channel, the PLC, the operator's
// screen and the plant's view. Destroyed in reverse: the web server goes before what it reads, and
// the records before the PLC (their writer publishes to it).
struct Services {
  std::unique_ptr<services::RecipeSwitcher> switcher;
  std::unique_ptr<services::ControlServer> control;
  std::unique_ptr<services::RecipeChangeWorker> recipe_changes;  // the PLC's, off the frame thread
  std::unique_ptr<services::PlcLink> plc;
  plc_io::SteadyClock plc_clock;
  std::unique_ptr<services::LiveFeed> feed;          // the loop's snapshot, for the HMI and /metrics
  std::unique_ptr<services::MqttPublisher> mqtt;
  std::unique_ptr<services::LineRecords> records;
  std::unique_ptr<services::RecordsView> records_view;  // what the HMI's record pages read
  services::LoopMailbox mailbox;                     // the HMI's changes, taken between frames
  std::unique_ptr<services::WebServer> web;
  services::SystemdNotifier notifier;                // READY and the frame loop's watchdog pings
  line::Counters carried;                            // earlier batches', as the PLC carries them
  services::FaultSources faults;                     // the records' and the head's, this cycle
  std::uint64_t verdicts = 0;                        // cell-wide verdict number when no records are kept

  ~Services() {
    if (web) web->stop();
    web.reset();
    records_view.reset();
    records.reset();  // its writer's last batch publishes to the PLC and the plant
    if (mqtt) mqtt->stop();
  }
  // What every cycle of the frame loop tells the services beside the PLC's and the channel's.
  void cycle(CellLoop& loop, bool running) {
    notifier.ping();
    mailbox.service(loop);
    if (!feed && !mqtt) return;
    const line::Counters now = counters_now(loop);
    if (feed) feed->on_cycle(loop, now, switcher->active_name(), loop.active_recipe_number(), plc.get(), faults, running);
    if (mqtt) mqtt->counters(now, switcher->active_name());
  }
  line::Counters counters_now(const CellLoop& loop) const {
    if (plc) return plc->counters(loop);  // the PLC's reset bit zeroes these too
    line::Counters c = carried;
    c += loop.counters();
    return c;
  }
  // A batch's loop ends: its counters carry over, and the plant hears the batch's final ones.
  void batch_end(const CellLoop& loop) {
    if (mqtt) mqtt->counters(counters_now(loop), switcher->active_name(), true);
    carried += loop.counters();
    if (feed) feed->on_batch_end();
  }
  // The HMI's reset: what the PLC's reset bit does, and the records' counters too, with who asked.
  std::string reset_counters(CellLoop& loop, const std::string& who) {
    if (plc) plc->reset_counters(loop);
    else loop.reset_counters();
    carried = line::Counters{};
    if (records) records->records().reset_counters(who, "the HMI's counter reset");
    return "reset: the counters are zero";
  }
};

// What a record says of the recipe that judged it.
services::RecipeInfo recipe_info(const recipes::Recipe& r) {
  return {r.name, r.number, services::recipe_version_of(r.folder), recipes::to_string(r.method)};
}

// A verdict is published once its record has committed (the records' writer calls this), or at
// once when the cell keeps no records: to the PLC, the plant's broker and the run's hook.
void publish(Services& s, const RunHooks& hooks, const services::PartRecord& r, std::uint64_t number) {
  if (s.plc) s.plc->add_result(r.event);
  if (s.mqtt) s.mqtt->verdict(r.event, number, r.recipe);
  if (hooks.on_published) hooks.on_published(r);
}

void start_records(const LineConfig& c, Services& s, const RunHooks& hooks) {
  if (c.records.db.empty()) return;
  const std::string what = c.simulated() ? fmt::format("the simulated line, seed {}", c.sim.seed)
                                         : std::string("camera ") + camera::to_string(c.camera_config.kind);
  s.records = std::make_unique<services::LineRecords>(
      c.records, services::StartInfo{c.name, c.file, c.calibration_file, what},
      [&s, &hooks](std::span<const services::PartRecord> parts) {
        for (const services::PartRecord& r : parts) publish(s, hooks, r, r.seq);
      });
  if (s.plc) {
    services::Records& records = s.records->records();
    s.plc->on_reset_counters([&records] { records.reset_counters("plc", "the PLC's reset bit (control bit 2)"); });
    s.plc->on_clear_fault([&records] { records.clear_fault(); });
  }
}

void start_plant_services(const LineConfig& c, Services& s) {
  if (c.mqtt) {
    services::MqttConfig mc = c.mqtt_config;
    mc.cell = c.name;
    s.mqtt = std::make_unique<services::MqttPublisher>(mc);
    s.mqtt->start();
  }
  if (!c.hmi) return;
  services::LiveFeedConfig fc;
  fc.cell = c.name;
  fc.frame_interval = std::chrono::milliseconds(c.hmi_frame_interval_ms);
  s.feed = std::make_unique<services::LiveFeed>(fc);
  if (s.records) s.records_view = std::make_unique<services::RecordsView>(c.records.db, services::pictures_folder_of(c.records));
  services::WebConfig wc = c.web;
  wc.recipe_library = c.recipe_library;
  services::WebActions actions;
  actions.switcher = s.switcher.get();
  actions.reset_counters = [&s](CellLoop& loop, const std::string& who) { return s.reset_counters(loop, who); };
  if (s.records) {
    services::Records& records = s.records->records();
    actions.log_refused = [&records, &s](const services::ChangeRecord& r) {
      records.event(services::kRefusedChange, r.who, r.detail, s.switcher->active_name());
    };
  }
  services::MqttPublisher* mqtt = s.mqtt.get();
  s.web = std::make_unique<services::WebServer>(wc, *s.feed, s.records_view.get(), s.mailbox, actions, [mqtt] {
    return mqtt ? std::optional(mqtt->state()) : std::nullopt;
  });
  if (const auto st = s.web->start(); !st.ok()) throw std::runtime_error(st.message);
  // The line ends with the port, like the PLC's: the tests read it when asked for any free one.
  plc_io::logger("hmi")->info("serving on http://{}:{}/", wc.bind_address, s.web->port());
}

void start_services(const LineConfig& c, const calibration::BeltFrame& frame, Services& s, const RunHooks& hooks) {
  // One switching path for the PLC and the operator's control channel.
  s.switcher = std::make_unique<services::RecipeSwitcher>(c.recipe_library, frame);
  if (!c.control_socket.empty()) {
    services::ControlConfig cc;
    cc.socket_path = c.control_socket;
    services::RecipeSwitcher& switcher = *s.switcher;
    s.control = std::make_unique<services::ControlServer>(cc, [&switcher](const std::string& request) {
      return services::decide_control_request(switcher, request);
    });
    if (const auto st = s.control->start(); !st.ok()) throw std::runtime_error("control channel: " + st.message);
    plc_io::logger("control")->info("listening on {}", c.control_socket.string());
  }
  if (c.plc) {
    const plc_io::ModbusServerConfig& mc = c.plc_server;
    s.plc = std::make_unique<services::PlcLink>(mc, s.plc_clock);
    services::RecipeSwitcher& switcher = *s.switcher;
    // The PLC selects a recipe by number from the library: prepared on the worker's thread,
    // rate-limited, and taken by the loop between frames.
    s.recipe_changes = std::make_unique<services::RecipeChangeWorker>(
        switcher, plc_io::ns_from_ms(c.recipe_change_interval_ms));
    services::RecipeChangeWorker& changes = *s.recipe_changes;
    s.plc->on_recipe_change([&changes](int number) { changes.request(number); },
                            [&changes, &switcher](CellLoop& loop) -> std::optional<bool> {
                              std::optional<services::PreparedRecipe> p = changes.take_prepared();
                              if (!p) return std::nullopt;
                              return switcher.apply(loop, std::move(*p), "plc").switched;
                            });
    if (const auto st = s.plc->start(); !st.ok()) throw std::runtime_error("modbus server: " + st.message);
    // The line ends with the port: the PLC tests read it from there when asked for any free one.
    plc_io::logger("modbus")->info("serving on {}:{}", mc.bind_address, s.plc->port());
  }
  start_records(c, s, hooks);
  start_plant_services(c, s);
  s.notifier.ready("serving line " + c.name);
}

// One loop's run: a product batch of the simulated line, or the whole run of any other camera.
struct Batch {
  std::string label;
  recipes::Recipe recipe;
  double along_mm = 0;                   // the part's length along the belt, for the zone
  std::unique_ptr<sim::Line> sim_line;   // camera kind sim
  std::uint32_t index = 0;               // the product within a round (the records' batch)
  bool last = true;
};

struct BatchOutcome {
  line::RunTable table;
  std::vector<line::JoinedVerdict> verdicts;
  bool scored = false;
};

// `view_head`: the simulated head the inspection camera is on (its view rendered from the head's
// pose at each exposure, in the grab: the renderer running ahead cannot know the pose to come).
std::unique_ptr<camera::Camera> make_camera_of(const LineConfig& c, Batch& b, plc_io::Clock& clock, const RunHooks& hooks,
                                               bool wall, sim::SimPanTiltHead* view_head) {
  if (c.simulated())
    return std::make_unique<sim::SimCamera>(*b.sim_line, clock, hooks.faults,
                                            sim::SimCameraTiming{.render_ahead = wall && view_head == nullptr}, view_head);
  camera::CameraConfig cc = c.camera_config;
  cc.aravis.width = c.width_px;
  cc.aravis.height = c.height_px;
  if (c.frame_rate_hz > 0) cc.aravis.frame_rate_hz = cc.v4l2.frame_rate_hz = cc.file.frame_rate_hz = c.frame_rate_hz;
  // The camera's own watchdog is the loop's (camera.timeout_ms; 0: three frame periods).
  const double rate_hz = c.frame_rate_hz > 0 ? c.frame_rate_hz : cc.aravis.frame_rate_hz;
  const plc_io::TimeNs timeout = c.frame_timeout_ms > 0 ? plc_io::ns_from_ms(c.frame_timeout_ms) : plc_io::ns_from_s(3.0 / rate_hz);
  cc.aravis.frame_timeout = cc.v4l2.frame_timeout = timeout;
  // Aravis's stream thread receives the frames the camera thread waits for: the same priority.
  cc.aravis.stream_thread_priority = c.realtime_priority;
  try {
    return camera::make_camera(cc, clock);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(c.file.string() + ": " + e.what());
  }
}

// The follow's trace beside the recording, and on the simulated line the head camera's view.
std::unique_ptr<HeadRecording> record_head(const LineConfig& c, HeadDevices& head, sim::Line* line,
                                           const std::filesystem::path& folder, bool wall, camera::RecordingFormat format) {
  auto* sim_head = c.head.kind == HeadKind::sim ? static_cast<sim::SimPanTiltHead*>(head.head.get()) : nullptr;
  if (wall && sim_head != nullptr) {
    plc_io::logger("record")->warn("{}: the head camera's view is recorded under virtual time only: "
                                   "the trace and its picture are written, the view is not", folder.string());
    sim_head = nullptr;
  }
  auto r = std::make_unique<HeadRecording>(folder, head.follower->controller().config(), sim_head ? line : nullptr, sim_head,
                                           line ? line->frame_rate_hz() : c.frame_rate_hz, format);
  head.follower->set_observer([rec = r.get()](const line::HeadSample& s) { rec->on_sample(s); });
  return r;
}

BatchOutcome run_batch(const LineConfig& c, Batch& b, Services& s, const RunHooks& hooks) {
  const bool wall = c.wall_clock();
  std::unique_ptr<plc_io::Clock> clock;
  plc_io::SteadyClock* wall_clock = nullptr;
  if (wall) {
    auto steady = std::make_unique<plc_io::SteadyClock>();
    wall_clock = steady.get();
    clock = std::move(steady);
  } else {
    clock = std::make_unique<plc_io::VirtualClock>();
  }
  ActuationFirstClock camera_clock(*clock);
  HeadDevices head = make_head(c, b.sim_line.get(), hooks.faults);
  std::unique_ptr<camera::Camera> cam =
      make_camera_of(c, b, wall ? *clock : camera_clock, hooks, wall, inspection_sim_head(c, head));
  if (hooks.wrap_camera) cam = hooks.wrap_camera(std::move(cam), b.sim_line.get());
  FieldDevices field(c.field_io, b.sim_line.get(), *clock, hooks.faults,
                     c.field_io.encoder == EncoderKind::recorded ? camera::make_recorded_belt(c.camera_config) : nullptr);
  // One recording folder a batch: each product of the simulated line has a belt of its own.
  const std::filesystem::path record_folder =
      hooks.record_dir.empty() ? std::filesystem::path() : (b.last && b.index == 0 ? hooks.record_dir : hooks.record_dir / b.label);
  if (!record_folder.empty()) {
    camera::FrameRecorderConfig rc;
    rc.folder = record_folder.string();
    rc.nominal_rate_hz = cam->info().frame_rate_hz > 0 ? cam->info().frame_rate_hz : 30.0;
    rc.wait_when_full = !wall;
    rc.format = hooks.record_format;
    cam = std::make_unique<RecordingCamera>(std::move(cam), field.belt(), rc);
  }
  if (const auto st = field.open(); !st.ok()) throw std::runtime_error(st.message);
  std::unique_ptr<HeadRecording> head_recording;
  if (head.follower && !record_folder.empty()) head_recording = record_head(c, head, b.sim_line.get(), record_folder, wall, hooks.record_format);
  if (const auto st = cam->open(); !st.ok()) {
    // A live camera that is not there yet is looked for in the background (ReconnectingCamera):
    // the cell starts in its safe state and leaves it when frames flow.
    if (!(st.code == plc_io::IoCode::unavailable && c.live_camera() && c.camera_config.reconnect))
      throw std::runtime_error(cam->name() + ": " + st.message);
    plc_io::logger("camera")->error("camera '{}': {}: starting without it", cam->name(), st.message);
  }
  const camera::CameraInfo info = cam->info();
  const cv::Size image(info.width > 0 ? info.width : c.width_px, info.height > 0 ? info.height : c.height_px);
  const calibration::BeltFrame frame = belt_frame_of(c, image);
  const LoopConfig config = loop_config(c, frame, image, b.along_mm);
  const bool inspection_on_head = head.head && c.head.aim.arrangement == tracking::Arrangement::inspection_on_head;
  if (inspection_on_head) {
    const double view_entry_mm = -frame.axis_x_px / frame.px_per_mm;
    // Held until the part's centre is past the trigger line, as the truth's next entry is.
    const double held_mm = config.inspect_from_x_mm - view_entry_mm + b.along_mm / 2.0;
    if (plc_io::ConfirmInput* sensor = field.part_sensor())
      head.follower->set_next_entry(
          cell::line::sensor_next_entry(*sensor, field.belt(), *clock, c.field_io.part_sensor_upstream_mm, held_mm));
    else if (b.sim_line)
      head.follower->set_next_entry(truth_next_entry(*b.sim_line, view_entry_mm, config.inspect_from_x_mm));
    head.follower->set_away_window(config.head_away_window_mm);
  }
  std::vector<PartEvent> events;
  s.switcher->started(b.recipe);
  if (s.records) s.records->begin_batch(static_cast<std::uint32_t>(b.index), *clock, recipe_info(b.recipe));
  // The verdict is handed to the records, under the recipe that judged it, and published once it
  // is on disk; its reject is already scheduled. Without records it is published at once. A batch
  // the writer cannot commit (disk full, database busy, fsync failure) must not end the loop with
  // rejects owed: the loop latches the record fault (safe state) at the next verdict after it.
  CellLoop* running = nullptr;
  std::uint64_t failed_batches_seen = s.records ? s.records->records().health().failed_batches : 0;
  auto sink = [&](const PartEvent& e) {
    s.switcher->note_verdict(e.sequence);
    if (head.follower) head.follower->on_verdict(e);
    if (s.records) {
      s.records->record(e);
      const services::RecordsHealth h = s.records->records().health();
      if (h.failed_batches > failed_batches_seen) {
        failed_batches_seen = h.failed_batches;
        running->latch_record_fault(fmt::format("{} verdicts not recorded: {}", h.unrecorded_parts, h.last_error));
      }
    } else {
      services::PartRecord unrecorded;
      unrecorded.event = e;
      unrecorded.recipe = s.switcher->active_name();
      publish(s, hooks, unrecorded, ++s.verdicts);
    }
    events.push_back(e);
  };
  CellLoop loop({*cam, field.belt(), field.reject(), *clock, field.confirm(), inspection_on_head ? head.head.get() : nullptr},
                line::Inspector(b.recipe, config.frame),
                config, sink);
  running = &loop;
  // The loop's observers: the records (pictures, pulses, confirmations), then the live view.
  if (s.records) loop.add_observer(s.records.get());
  if (s.feed) {
    s.feed->begin_batch(wall ? clock.get() : nullptr);
    loop.add_observer(s.feed.get());
  }
  if (!wall) camera_clock.before_sleep = [&loop](plc_io::TimeNs until) { loop.service_actuation(until); };
  // Without an encoder the PLC may tell the cell the belt's speed; the cell publishes the speed it
  // works with either way.
  if (s.plc) {
    plc_io::ConfiguredSpeedBelt* configured = field.configured_speed();
    s.plc->on_belt_speed(configured ? services::PlcLink::BeltSpeedSink([configured, &clock](double v) {
      if (const plc_io::IoStatus st = configured->set_speed(clock->now(), v); !st.ok())
        plc_io::logger("plc")->warn("belt speed {} mm/s from the PLC refused: {}; the belt keeps its speed", v, st.message);
      else
        plc_io::logger("plc")->info("belt speed set by the PLC: {} mm/s", v);
    }) : nullptr);
  }
  Progress progress(hooks.show_progress, b.label, b.sim_line ? c.sim.parts : 0);
  // A recipe change is a cell event naming who asked.
  auto switched_by = [&](const std::string& before, const char* who) {
    if (!s.records || s.switcher->active_name() == before) return;
    recipes::RecipeLibrary library(c.recipe_library);
    auto r = library.load_by_name(s.switcher->active_name());
    s.records->recipe_changed(r ? recipe_info(r.value()) : services::RecipeInfo{s.switcher->active_name(), loop.active_recipe_number(), "", ""}, who);
  };
  auto each_cycle = [&] {
    if (head.follower) {
      head.follower->cycle(loop);
      s.faults.head = head.follower->snapshot();
      if (s.plc) s.plc->set_head(s.faults.head);
    }
    if (s.records) {
      const services::RecordsHealth h = s.records->records().health();
      s.faults.records_fault = h.fault;
      s.faults.records_faults = static_cast<std::uint32_t>(h.failed_batches);
      if (s.plc) s.plc->set_record_fault(s.faults.records_fault, s.faults.records_faults);
      s.records->watch(services::cell_faults(loop.faults(), loop.counters(), s.faults), loop.in_safe_state());
    }
    std::string before = s.switcher->active_name();
    if (s.plc) s.plc->cycle(loop, loop.belt_speed_mm_s(), true);
    switched_by(before, "plc");
    before = s.switcher->active_name();
    if (s.control) s.control->service(loop);
    switched_by(before, "control channel");
    before = s.switcher->active_name();
    s.cycle(loop, true);
    switched_by(before, s.switcher->switched_by().c_str());  // the HMI's, naming its role
    if (hooks.each_cycle) hooks.each_cycle(loop);
  };
  if (wall) {
    // The belt starts now, not when the recipes began to load: the line's time 0 is the run's.
    wall_clock->restart();
    if (hooks.clock_started) hooks.clock_started(*clock);
    run_threaded(loop, progress, each_cycle, c.cpu, c.realtime_priority, hooks);
  } else {
    // Virtual time moves only with the loop, so one thread steps acquisition, processing and
    // actuation in order; every reject still fires at its own instant.
    const PinnedThread pin(c.cpu);
    if (hooks.clock_started) hooks.clock_started(*clock);
    while (!stop_asked(hooks) && loop.cycle()) {
      each_cycle();
      progress.update(loop.counters());
    }
  }
  loop.finish();
  if (head_recording) head_recording->close();
  // Every verdict of the batch durable and queued for the PLC before its last snapshot.
  if (s.records) s.records->end_batch();
  progress.done();
  const Counters at_end = loop.counters();  // the run's table, whatever the PLC does afterwards
  if (s.plc) s.plc->cycle(loop, loop.belt_speed_mm_s(), false);
  // The final state stays readable, and the PLC's commands and the operator's requests answered,
  // a while after the run.
  s.cycle(loop, false);
  if (s.plc || s.control || s.web) {
    const double linger = b.last && !stop_asked(hooks) ? c.linger_s : 0.0;
    for (auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(linger);
         std::chrono::steady_clock::now() < until && !stop_asked(hooks);) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      if (s.plc) s.plc->cycle(loop, loop.belt_speed_mm_s(), false);
      if (s.control) s.control->service(loop);
      s.cycle(loop, false);
    }
  }
  s.batch_end(loop);  // before the PLC carries the loop's counters over
  if (s.plc) {
    s.plc->carry_over(loop);
    s.plc->on_belt_speed(nullptr);  // the belt source goes with this batch
  }
  field.close();
  head.close();
  cam->close();

  BatchOutcome out;
  out.table.label = b.label;
  out.table.belt_speed_mm_s = b.sim_line ? b.sim_line->config().belt_speed_mm_s : loop.belt_speed_mm_s();
  out.table.frame_rate_hz = b.sim_line ? b.sim_line->frame_rate_hz() : info.frame_rate_hz;
  out.table.strike_tolerance_mm = c.strike_tolerance_mm;
  out.table.counters = at_end;
  out.table.timing = loop.timing();
  if (head.follower) out.table.head = head.follower->report();
  if (b.sim_line) {
    out.table.truth = line::score_against(sim::truth_of(*b.sim_line), events, sim::place_on(*b.sim_line), &out.verdicts);
    out.table.arm = sim::arm_score(*b.sim_line, out.verdicts, c.strike_tolerance_mm);
    out.scored = true;
  } else if (hooks.truth) {
    out.table.truth = line::score_against(*hooks.truth, events, {}, &out.verdicts);
    out.scored = true;
  } else {
    for (const PartEvent& e : events) out.verdicts.push_back({e, std::nullopt});
  }
  return out;
}

// The batches of one round (the simulated line's products; round r runs with seeds past round r-1's).
std::vector<Batch> batches_of(const LineConfig& c, const RunHooks& hooks, int round = 0, bool last_round = true) {
  std::vector<Batch> batches;
  if (c.simulated() || hooks.simulated_world) {
    for (std::size_t i = 0; i < c.sim.products.size(); ++i) {
      Batch b;
      const sim::Product product = product_named(c.sim.products[i]);
      b.label = sim::to_string(product);
      b.recipe = load_recipe(c, product == sim::Product::can ? c.sim.can_recipe : c.sim.gear_recipe);
      b.along_mm = sim::nominal_size(product).along_mm;
      const std::uint64_t seed = c.sim.seed + i + static_cast<std::uint64_t>(round) * c.sim.products.size();
      b.sim_line = std::make_unique<sim::Line>(sim_line_config(c, product, seed, hooks));
      b.index = static_cast<std::uint32_t>(i);
      b.last = last_round && i + 1 == c.sim.products.size();
      batches.push_back(std::move(b));
    }
    return batches;
  }
  Batch b;
  b.recipe = load_recipe(c, c.active_recipe);
  b.label = b.recipe.name;
  b.along_mm = b.recipe.size_x_mm;
  batches.push_back(std::move(b));
  return batches;
}

}  // namespace

bool may_run_on_cpu(int cpu) {
  cpu_set_t allowed;
  CPU_ZERO(&allowed);
  return cpu >= 0 && cpu < CPU_SETSIZE && sched_getaffinity(0, sizeof(allowed), &allowed) == 0 && CPU_ISSET(cpu, &allowed);
}

double min_whole_view_frame_rate_hz(const LineConfig& c) {
  if (!c.simulated()) return 0.0;
  double needed = 0.0;
  const cv::Size image(c.width_px, c.height_px);
  const calibration::BeltFrame frame = belt_frame_of(c, image);
  for (const std::string& p : c.sim.products) {
    const double zone_mm = zone_of(c, frame, image, sim::nominal_size(product_named(p)).along_mm).whole_view_window_mm;
    needed = std::max(needed, c.sim.speed_mm_s / std::max(zone_mm, 1.0));
  }
  return needed;
}

LineConfig resolved(const LineConfig& c) {
  LineConfig r = c;
  const cv::Size image(c.width_px, c.height_px);
  const calibration::BeltFrame frame = belt_frame_of(c, image);
  if (!r.axis_x_px) r.axis_x_px = frame.axis_x_px;
  if (!r.axis_y_px) r.axis_y_px = frame.axis_y_px;
  double along = 0.0;
  if (c.simulated()) {
    for (const std::string& p : c.sim.products) along = std::max(along, sim::nominal_size(product_named(p)).along_mm);
    if (r.frame_rate_hz <= 0) {
      for (const std::string& p : c.sim.products) {
        RunHooks none;
        r.frame_rate_hz = std::max(r.frame_rate_hz, sim::Line(sim_line_config(c, product_named(p), c.sim.seed, none)).frame_rate_hz());
      }
    }
  } else {
    along = load_recipe(c, c.active_recipe).size_x_mm;
  }
  const Zone z = zone_of(c, frame, image, along);
  if (!r.trigger_x_mm) r.trigger_x_mm = z.trigger_x_mm;
  if (!r.exit_x_mm) r.exit_x_mm = z.exit_x_mm;
  // A default path (the recipe library, the MQTT queue) is relative to where cell runs, a path written
  // in a file to the file's folder: printed absolute, the configuration reads back the same.
  for (std::filesystem::path* p : {&r.recipe_library, &r.mqtt_config.queue_dir})
    if (!p->empty() && p->is_relative()) *p = std::filesystem::absolute(*p).lexically_normal();
  return r;
}

RunResult run_line(const LineConfig& c, const RunHooks& hooks) {
  // Refused before the line, the PLC link or the control channel start.
  if (c.cpu >= 0 && !may_run_on_cpu(c.cpu))
    throw std::runtime_error("--cpu (loop.cpu) " + std::to_string(c.cpu) + ": not one of the CPUs this process may run on");
  if (!hooks.write_truth.empty() && (!c.simulated() || c.sim.products.size() != 1))
    throw std::runtime_error("--write-truth: one product of the simulated line at a time (each product's belt starts at 0)");
  const auto started = std::chrono::steady_clock::now();
  const int rounds = c.simulated() ? c.sim.rounds : 1;
  std::vector<Batch> batches = batches_of(c, hooks, 0, rounds == 1);
  Services services;
  start_services(c, belt_frame_of(c, cv::Size(c.width_px, c.height_px)), services, hooks);
  RunResult result;
  line::Truth written;
  for (int round = 0; rounds == 0 || round < rounds; ++round) {
    // A run of many rounds (a service) keeps the last round's tables and verdicts only.
    if (round > 0) {
      batches = batches_of(c, hooks, round, round + 1 == rounds);
      result.tables.clear();
      result.verdicts.clear();
    }
    for (Batch& b : batches) {
      if (stop_asked(hooks)) break;
      BatchOutcome o = run_batch(c, b, services, hooks);
      result.tables.push_back(std::move(o.table));
      result.verdicts.insert(result.verdicts.end(), o.verdicts.begin(), o.verdicts.end());
      result.scored = result.scored || o.scored;
      if (b.sim_line && !hooks.write_truth.empty()) {
        const line::Truth t = sim::truth_of(*b.sim_line);
        written.parts.insert(written.parts.end(), t.parts.begin(), t.parts.end());
      }
    }
    if (stop_asked(hooks)) break;
  }
  services.notifier.stopping();
  if (!hooks.write_truth.empty()) line::save_truth(written, hooks.write_truth);
  result.stopped = stop_asked(hooks);
  if (services.records) services.records->records().stop(result.stopped ? "stopped by a signal" : "the run ended");
  result.elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  return result;
}

}  // namespace cell::app
