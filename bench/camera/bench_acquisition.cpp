// Acquisition over loopback GigE Vision: Aravis's fake camera served in this process sends frames
// over real GVSP to AravisCamera; an acquisition thread grabs them and hands them through a
// bounded queue to a consuming thread, as the cell's loop takes them. Prints one JSON object:
// frames per second received, frames lost (sequence gaps, incomplete frames, queue drops), and
// the latency from the camera's timestamp (the host's CLOCK_MONOTONIC when the fake camera made
// the frame, carried in the image's first 8 bytes) to the consuming thread, p50 / p99 / max.
//
// Baseline, same run: Aravis's own stream popped directly (arv_stream_timeout_pop_buffer), no
// conversion, no queue, no second thread: what the transport alone costs.
//
// `cell_loop`, same run: the cell's own frame loop (CellLoop: acquire on one thread, detect, track,
// inspect and decide on another, actuation on a third) on the simulator's frames of gears, drawn
// ahead into a ring and copied into each GVSP payload by the fake camera, through the camera stack
// `cell run` builds for kind aravis (make_camera: ReconnectingCamera over AravisCamera). Each frame
// carries four times, split into stages: the camera's stamp (the fill, on the fake camera's
// thread) -> Aravis's receive stamp of its first packet (the sender and the kernel) -> grab()
// returned on the acquisition thread (Aravis's stream thread and our conversion) -> the processing
// thread took it (the hand-off) -> the loop was done with it.
//
//   bench_camera_acquisition [--duration-s 60] [--baseline-s 10] [--socket-buffer BYTES]
//                            [--packet-size BYTES (8192; 0 = what Aravis negotiates)]
//                            [--realtime-priority N (0)] [--packet-socket on|off|auto (auto)]
//                            [--only cell_loop]
//
// --realtime-priority N runs the threads the cell runs at SCHED_FIFO N under `cell run
// --realtime-priority N`: the processing thread, the acquisition thread and Aravis's stream thread
// (the receiver; the baseline's too, with its popping thread). The fake camera's sender, standing
// for the camera, keeps its normal priority. --packet-socket off makes Aravis read the stream through a
// plain UDP socket, on through its AF_PACKET ring (which it uses when it may, e.g. as root), and auto
// chooses as the cell's camera.packet_socket: auto does (the socket where net.core.rmem_max lets
// its buffer hold 3 frames).
//
// Runs in a private network namespace (needs root or CAP_SYS_ADMIN), like every Aravis test.
#include <pthread.h>
#include <sched.h>
#include <time.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <fstream>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <arv.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "cell/camera/aravis_camera.hpp"
#include "cell/camera/gv_fake_camera.hpp"
#include "cell/camera/make_camera.hpp"
#include "cell/camera/private_network.hpp"
#include "cell/line/bounded_queue.hpp"
#include "cell/line/cell_loop.hpp"
#include "cell/line/realtime_thread.hpp"
#include "cell/sim/line.hpp"
#include "cell/sim/twins.hpp"
#include "plc_io/belt_sources.hpp"
#include "recipes/library.hpp"

using namespace cell::camera;
using nlohmann::json;

namespace {

struct Case {
  int width;
  int height;
  double rate_hz;
};

struct Options {
  int socket_buffer = 0;
  int packet_size = 8192;  // a jumbo-frame GigE link; loopback's MTU is 64 KiB
  int realtime_priority = 0;
  cell::camera::StreamReader packet_socket = cell::camera::StreamReader::automatic;
};

// The fake camera's clock. Monotonic, as a real camera's own clock is: CLOCK_REALTIME may be
// stepped while a run lasts (once here a minute's figures came out 149 ms negative), and an offset
// taken at the start would then misplace every stamp after the step.
std::uint64_t camera_clock_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::uint64_t>(ts.tv_sec) * 1'000'000'000u + static_cast<std::uint64_t>(ts.tv_nsec);
}

// The fake camera's frames: a fixed noise image, stamped with the time it was made.
FakeFill stamping_fill(int width, int height) {
  auto noise = std::make_shared<cv::Mat>(height, width, CV_8UC1);
  cv::randu(*noise, 0, 256);
  return [noise](FakeFrame& frame) {
    std::memcpy(frame.data, noise->data, std::min(frame.size, noise->total()));
    const std::uint64_t now = camera_clock_ns();
    std::memcpy(frame.data, &now, sizeof(now));
    frame.timestamp_ns = now;
  };
}

std::uint64_t stamp_of(const std::uint8_t* data) {
  std::uint64_t t = 0;
  std::memcpy(&t, data, sizeof(t));
  return t;
}

json latency_json(std::vector<double> ms) {
  if (ms.empty()) return nullptr;
  std::sort(ms.begin(), ms.end());
  const auto at = [&ms](double q) {
    return ms[std::min(ms.size() - 1, static_cast<std::size_t>(q * static_cast<double>(ms.size())))];
  };
  return {{"p50", at(0.50)}, {"p99", at(0.99)}, {"max", ms.back()}, {"samples", ms.size()}};
}

// Acquisition thread -> bounded queue -> consuming thread, for `seconds`.
json run_cell_path(const Case& c, double seconds, const Options& o) {
  GvFakeCamera fake({"BENCH1", {}, 0.0}, stamping_fill(c.width, c.height));
  plc_io::SteadyClock clock;
  AravisCameraConfig config;
  config.device_id = fake.device_id();
  config.width = c.width;
  config.height = c.height;
  config.frame_rate_hz = c.rate_hz;
  config.exposure_time_us = 1000.0;
  config.buffer_count = 16;
  config.socket_buffer_bytes = o.socket_buffer;
  config.packet_size_bytes = o.packet_size;
  config.packet_socket = o.packet_socket;
  config.stream_thread_priority = o.realtime_priority;
  AravisCamera camera(config, clock);
  const plc_io::IoStatus opened = camera.open();
  if (!opened.ok()) return {{"error", opened.message}};

  constexpr std::size_t kQueue = 4;
  std::mutex mutex;
  std::condition_variable ready;
  std::deque<Frame> queue;
  std::atomic<bool> done{false};
  std::uint64_t queue_drops = 0, grab_faults = 0, first_seq = 0, last_seq = 0, delivered = 0;
  std::vector<double> latency_ms;
  latency_ms.reserve(static_cast<std::size_t>(seconds * c.rate_hz * 1.2) + 16);

  std::thread consumer([&] {
    const cell::line::RealtimeThread realtime(o.realtime_priority);
    std::unique_lock lock(mutex);
    for (;;) {
      ready.wait(lock, [&] { return done || !queue.empty(); });
      if (queue.empty()) return;
      Frame f = std::move(queue.front());
      queue.pop_front();
      lock.unlock();
      const std::uint64_t now = camera_clock_ns();
      latency_ms.push_back(static_cast<double>(now - stamp_of(f.image.data)) * 1e-6);
      lock.lock();
    }
  });
  std::optional<cell::line::RealtimeThread> realtime(o.realtime_priority);
  const auto start = std::chrono::steady_clock::now();
  const auto stop = start + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < stop) {
    Frame f;
    if (!camera.grab(f, plc_io::ns_from_ms(1000)).ok()) {
      ++grab_faults;
      continue;
    }
    if (delivered++ == 0) first_seq = f.sequence;
    last_seq = f.sequence;
    std::lock_guard lock(mutex);
    if (queue.size() >= kQueue) {
      ++queue_drops;
      continue;
    }
    queue.push_back(std::move(f));
    ready.notify_one();
  }
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  realtime.reset();
  {
    std::lock_guard lock(mutex);
    done = true;
  }
  ready.notify_all();
  consumer.join();
  const CameraStats s = camera.stats();
  const std::uint64_t made = delivered ? last_seq - first_seq + 1 : 0;
  return {{"frames_received", delivered},
          {"frames_made_in_window", made},
          {"frames_lost", made - delivered + queue_drops},
          {"frames_corrupt", s.frames_corrupt},
          {"frames_missed", s.frames_missed},
          {"queue_drops", queue_drops},
          {"grab_faults", grab_faults},
          {"fps", static_cast<double>(delivered) / elapsed},
          {"duration_s", elapsed},
          {"latency_ms", latency_json(latency_ms)},
          {"socket_buffer_requested_bytes", s.socket_buffer_requested_bytes},
          {"socket_buffer_granted_bytes", s.socket_buffer_granted_bytes},
          {"packet_size_bytes", s.packet_size_bytes},
          {"packets_received", s.packets_received},
          {"packets_missing", s.packets_missing},
          {"packets_resent", s.packets_resent},
          {"stream_underruns", s.stream_underruns}};
}

// The baseline's stream thread at the priority AravisCamera gives its own (user data: the priority).
void raise_stream_thread(void* priority, ArvStreamCallbackType type, ArvBuffer*) {
  sched_param sp{};
  sp.sched_priority = *static_cast<const int*>(priority);
  if (type == ARV_STREAM_CALLBACK_TYPE_INIT && sp.sched_priority > 0 &&
      pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) != 0)
    std::fprintf(stderr, "bench_camera_acquisition: baseline stream thread at normal priority\n");
}

// Baseline: Aravis's stream popped on this thread, nothing else.
json run_raw_aravis(const Case& c, double seconds, const Options& o) {
  GvFakeCamera fake({"BENCH2", {}, 0.0}, stamping_fill(c.width, c.height));
  ArvCamera* camera = arv_camera_new(fake.device_id().c_str(), nullptr);
  if (camera == nullptr) return {{"error", "no camera"}};
  arv_camera_set_region(camera, 0, 0, c.width, c.height, nullptr);
  arv_camera_set_frame_rate(camera, c.rate_hz, nullptr);
  if (o.packet_size > 0) arv_camera_gv_set_packet_size(camera, o.packet_size, nullptr);
  const guint payload = arv_camera_get_payload(camera, nullptr);
  // The same reader as the cell's camera chooses.
  const cell::camera::StreamChoice reader = cell::camera::choose_stream_reader(
      o.packet_socket, cell::camera::kernel_rmem_max_bytes(), static_cast<long>(payload), o.socket_buffer);
  if (reader.udp_socket) arv_camera_gv_set_stream_options(camera, ARV_GV_STREAM_OPTION_PACKET_SOCKET_DISABLED);
  ArvStream* stream = arv_camera_create_stream(camera, raise_stream_thread,
                                               const_cast<int*>(&o.realtime_priority), nullptr);
  if (reader.socket_buffer_bytes > 0)
    g_object_set(stream, "socket-buffer", ARV_GV_STREAM_SOCKET_BUFFER_FIXED, "socket-buffer-size",
                 static_cast<gint>(reader.socket_buffer_bytes), nullptr);
  for (int i = 0; i < 16; ++i) arv_stream_push_buffer(stream, arv_buffer_new_allocate(payload));
  arv_camera_start_acquisition(camera, nullptr);
  std::vector<double> latency_ms;
  std::uint64_t ok = 0, failed = 0;
  std::optional<cell::line::RealtimeThread> realtime(o.realtime_priority);
  const auto start = std::chrono::steady_clock::now();
  const auto stop = start + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < stop) {
    ArvBuffer* b = arv_stream_timeout_pop_buffer(stream, 1'000'000);
    if (b == nullptr) continue;
    if (arv_buffer_get_status(b) == ARV_BUFFER_STATUS_SUCCESS) {
      size_t size = 0;
      const auto* data = static_cast<const std::uint8_t*>(arv_buffer_get_data(b, &size));
      latency_ms.push_back(static_cast<double>(camera_clock_ns() - stamp_of(data)) * 1e-6);
      ++ok;
    } else {
      ++failed;
    }
    arv_stream_push_buffer(stream, b);
  }
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  realtime.reset();
  arv_camera_stop_acquisition(camera, nullptr);
  g_object_unref(stream);
  g_object_unref(camera);
  return {{"frames_received", ok}, {"frames_failed", failed},
          {"fps", static_cast<double>(ok) / elapsed}, {"duration_s", elapsed},
          {"latency_ms", latency_json(latency_ms)}};
}

// ---- The cell's loop on the frames ----

constexpr double kPxPerMm = 3.0;
constexpr double kBeltMmS = 400.0;
constexpr double kExposureUs = 1000.0;
constexpr std::size_t kRingFrames = 100;

// The simulator's gears at 400 mm/s, drawn ahead (rendering is the simulator's cost, not the
// camera's): a ring of frames the fake camera copies from, its own stamp in the first 8 bytes.
std::shared_ptr<std::vector<cv::Mat>> gear_ring(const Case& c) {
  cell::sim::LineConfig lc;
  lc.product = cell::sim::Product::gear;
  lc.parts = 1000;
  lc.belt_speed_mm_s = kBeltMmS;
  lc.width_px = c.width;
  lc.height_px = c.height;
  lc.px_per_mm = kPxPerMm;
  lc.frame_rate_hz = c.rate_hz;
  cell::sim::Line line(lc);
  auto ring = std::make_shared<std::vector<cv::Mat>>(kRingFrames);
  // From the moment the first gear is in view.
  const double first_s = (line.truth().front().u_mm * -1.0 - c.width / 2.0 / kPxPerMm) / kBeltMmS;
  for (std::size_t k = 0; k < kRingFrames; ++k)
    line.render(plc_io::ns_from_s(std::max(0.0, first_s) + static_cast<double>(k) / c.rate_hz), (*ring)[k]);
  return ring;
}

FakeFill ring_fill(std::shared_ptr<std::vector<cv::Mat>> ring) {
  return [ring](FakeFrame& frame) {
    const cv::Mat& image = (*ring)[frame.index % ring->size()];
    std::memcpy(frame.data, image.data, std::min(frame.size, image.total()));
    const std::uint64_t now = camera_clock_ns();
    std::memcpy(frame.data, &now, sizeof(now));
    frame.timestamp_ns = now;
  };
}

// The loop's setup as the composition root makes it for a 20 mm part in this view (bench-sized).
cell::line::LoopConfig loop_config_for(const Case& c) {
  cell::line::LoopConfig l;
  l.frame.px_per_mm = kPxPerMm;
  l.frame.axis_x_px = c.width / 2.0;
  l.frame.axis_y_px = c.height / 2.0;
  const double half_view_mm = c.width / 2.0 / kPxPerMm, along_mm = 20.0;
  l.tracker.view_exit_x_mm = half_view_mm;
  l.tracker.gate_mm = 7.0;
  l.inspect_from_x_mm = (-half_view_mm + along_mm / 2.0) / 2.0;
  l.whole_view_window_mm = half_view_mm - along_mm / 2.0 - l.inspect_from_x_mm;
  return l;  // the reject arm where the line's defaults put it (plc_io/reject_defaults.hpp)
}

// Per frame: when it was stamped by the camera, received, grabbed, taken and done (ns on the cell's
// clock). The camera's stamp is CLOCK_MONOTONIC, put onto the cell's clock by their offset.
struct Stages {
  std::vector<double> camera_to_processing, sender, receive_to_grab, hand_off, loop;
  void add(std::int64_t stamp, std::int64_t received, std::int64_t grabbed, std::int64_t taken, std::int64_t done) {
    const auto ms = [](std::int64_t a, std::int64_t b) { return static_cast<double>(b - a) * 1e-6; };
    camera_to_processing.push_back(ms(stamp, taken));
    sender.push_back(ms(stamp, received));
    receive_to_grab.push_back(ms(received, grabbed));
    hand_off.push_back(ms(grabbed, taken));
    loop.push_back(ms(taken, done));
  }
};

json run_cell_loop(const Case& c, double seconds, const Options& o) {
  GvFakeCamera fake({"BENCH3", {}, 0.0}, ring_fill(gear_ring(c)));
  plc_io::SteadyClock clock;
  CameraConfig cc;
  cc.kind = CameraKind::aravis;
  cc.aravis.device_id = fake.device_id();
  cc.aravis.width = c.width;
  cc.aravis.height = c.height;
  cc.aravis.frame_rate_hz = c.rate_hz;
  cc.aravis.exposure_time_us = kExposureUs;
  cc.aravis.buffer_count = 16;
  cc.aravis.socket_buffer_bytes = o.socket_buffer;
  cc.aravis.packet_size_bytes = o.packet_size;
  cc.aravis.packet_socket = o.packet_socket;
  cc.aravis.stream_thread_priority = o.realtime_priority;
  cc.aravis.frame_timeout = plc_io::ns_from_s(3.0 / c.rate_hz);
  const std::unique_ptr<Camera> camera = make_camera(cc, clock);
  auto recipe = recipes::RecipeLibrary(CELL_SOURCE_DIR "/recipes/products").load_by_name("gear20");
  if (!recipe) return {{"error", recipe.error().message()}};
  cell::sim::Line arm_line(cell::sim::LineConfig{});  // the simulated arm strikes nothing that matters
  cell::sim::SimRejectArm arm(arm_line);
  arm.open();
  plc_io::ConfiguredSpeedBelt belt(kBeltMmS);
  belt.open();
  const cell::line::LoopConfig config = loop_config_for(c);
  clock.restart();
  cell::line::CellLoop loop({*camera, belt, arm, clock, nullptr}, cell::line::Inspector(recipe.value(), config.frame),
                            config, nullptr);
  // The camera streams only once the loop is ready: frames sent while the recipe loads would wait
  // in Aravis's buffers (or be lost when they run out) and count as the loop's lag.
  if (const plc_io::IoStatus s = camera->open(); !s.ok()) return {{"error", s.message}};
  const std::int64_t camera_minus_cell = static_cast<std::int64_t>(camera_clock_ns()) - clock.now();

  struct Grab {
    plc_io::IoStatus status;
    Frame frame;
    std::int64_t grabbed = 0;
  };
  cell::line::BoundedQueue<Grab> queue(4);
  std::atomic<bool> done{false};
  std::uint64_t delivered = 0, first_seq = 0, last_seq = 0, grab_faults = 0;
  Stages stages;
  stages.camera_to_processing.reserve(static_cast<std::size_t>(seconds * c.rate_hz * 1.2) + 16);
  loop.start_actuation();
  std::thread acquisition([&] {
    const cell::line::RealtimeThread realtime(o.realtime_priority);
    while (!done) {
      Grab g;
      g.status = loop.acquire(g.frame, g.grabbed);
      if (g.status.ok()) {
        if (delivered++ == 0) first_seq = g.frame.sequence;
        last_seq = g.frame.sequence;
      } else {
        ++grab_faults;
      }
      queue.push(std::move(g));
    }
    queue.close();
  });
  const auto start = std::chrono::steady_clock::now();
  std::thread stopper([&] {
    std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
    done = true;
  });
  std::optional<cell::line::RealtimeThread> realtime(o.realtime_priority);
  std::size_t dropped_seen = 0;
  while (auto g = queue.pop()) {
    if (const std::size_t dropped = queue.dropped(); dropped != dropped_seen) {
      loop.note_frames_dropped(dropped - dropped_seen);
      dropped_seen = dropped;
    }
    const std::int64_t taken = clock.now();
    loop.handle(g->status, g->frame, g->grabbed);
    if (!g->status.ok()) continue;
    const auto stamp = static_cast<std::int64_t>(stamp_of(g->frame.image.data)) - camera_minus_cell;
    const std::int64_t received = g->frame.exposure + static_cast<std::int64_t>(kExposureUs * 500.0);
    stages.add(stamp, received, g->grabbed, taken, clock.now());
  }
  realtime.reset();
  acquisition.join();
  stopper.join();
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  loop.finish();
  const CameraStats s = camera->stats();
  const cell::line::Counters counters = loop.counters();
  camera->close();
  const std::uint64_t made = delivered ? last_seq - first_seq + 1 : 0;
  return {{"frames_received", delivered},
          {"frames_made_in_window", made},
          {"frames_lost", made - delivered + queue.dropped()},
          {"frames_corrupt", s.frames_corrupt},
          {"queue_drops", queue.dropped()},
          {"grab_faults", grab_faults},
          {"fps", static_cast<double>(delivered) / elapsed},
          {"duration_s", elapsed},
          {"latency_ms", latency_json(stages.camera_to_processing)},
          {"stages_ms",
           {{"camera_stamp_to_aravis_receive", latency_json(stages.sender)},
            {"aravis_receive_to_grab_returned", latency_json(stages.receive_to_grab)},
            {"grab_returned_to_processing_thread", latency_json(stages.hand_off)},
            {"loop_handle", latency_json(stages.loop)}}},
          {"loop",
           {{"frames", counters.frames},
            {"parts", counters.parts},
            {"frames_dropped", counters.frames_dropped},
            {"frames_late", counters.frames_late},
            {"timing_faults", counters.timing_faults},
            {"camera_faults", counters.camera_faults},
            {"frame_lag_ms", {{"p50", loop.timing().frame_lag.percentile(50)}, {"p99", loop.timing().frame_lag.percentile(99)}}}}},
          {"socket_buffer_granted_bytes", s.socket_buffer_granted_bytes},
          {"packet_size_bytes", s.packet_size_bytes},
          {"packets_missing", s.packets_missing},
          {"packets_resent", s.packets_resent},
          {"stream_underruns", s.stream_underruns}};
}

long read_number(const char* path) {
  long v = -1;
  std::ifstream(path) >> v;
  return v;
}

// The machine's load when the run started: figures taken while others compile are noisy.
double read_loadavg() {
  double v = -1.0;
  std::ifstream("/proc/loadavg") >> v;
  return v;
}

}  // namespace

int main(int argc, char** argv) {
  double duration_s = 60.0, baseline_s = 10.0;
  Options o;
  std::string only;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string key = argv[i];
    const std::string value = argv[i + 1];
    if (key == "--duration-s") duration_s = std::atof(value.c_str());
    else if (key == "--only") only = value;
    else if (key == "--baseline-s") baseline_s = std::atof(value.c_str());
    else if (key == "--socket-buffer") o.socket_buffer = std::atoi(value.c_str());
    else if (key == "--packet-size") o.packet_size = std::atoi(value.c_str());
    else if (key == "--realtime-priority") o.realtime_priority = std::atoi(value.c_str());
    else if (key == "--packet-socket" && (value == "on" || value == "off" || value == "auto"))
      o.packet_socket = value == "on"    ? cell::camera::StreamReader::packet_ring
                        : value == "off" ? cell::camera::StreamReader::udp_socket
                                         : cell::camera::StreamReader::automatic;
    else {
      std::fprintf(stderr, "usage: %s [--duration-s S] [--baseline-s S] [--socket-buffer BYTES] [--packet-size BYTES] "
                   "[--realtime-priority 1..99] [--packet-socket on|off|auto] [--only cell_loop]\n", argv[0]);
      return 2;
    }
  }
  if (o.realtime_priority < 0 || o.realtime_priority > 99) {
    std::fprintf(stderr, "bench_camera_acquisition: --realtime-priority: expected 0..99, got %d\n", o.realtime_priority);
    return 2;
  }
  if (const std::string why = enter_private_network(); !why.empty()) {
    std::fprintf(stderr, "bench_camera_acquisition: %s\n", why.c_str());
    return 2;
  }
  json out;
  out["bench"] = "camera_acquisition_gige_loopback";
  out["host"] = {{"net.core.rmem_max", read_number("/proc/sys/net/core/rmem_max")},
                 {"net.core.rmem_default", read_number("/proc/sys/net/core/rmem_default")},
                 {"cpus", std::thread::hardware_concurrency()},
                 {"loadavg_1min_at_start", read_loadavg()}};
  out["options"] = {{"duration_s", duration_s}, {"baseline_s", baseline_s}, {"socket_buffer_bytes", o.socket_buffer},
                    {"packet_size_asked_bytes", o.packet_size}, {"realtime_priority", o.realtime_priority},
                    {"packet_socket", o.packet_socket == cell::camera::StreamReader::packet_ring ? "on"
                                      : o.packet_socket == cell::camera::StreamReader::udp_socket ? "off"
                                                                                                  : "auto"}};
  try {
    for (const Case& c : {Case{640, 480, 100.0}, Case{1280, 1024, 30.0}}) {
      json run;
      run["size"] = std::to_string(c.width) + "x" + std::to_string(c.height);
      run["rate_hz"] = c.rate_hz;
      run["packet_size_asked_bytes"] = o.packet_size;
      run["cell_loop"] = run_cell_loop(c, duration_s, o);
      if (only.empty()) {
        run["cell"] = run_cell_path(c, duration_s, o);
        run["baseline_raw_aravis"] = run_raw_aravis(c, std::min(duration_s, baseline_s), o);
      }
      out["runs"].push_back(run);
    }
  } catch (const std::exception& e) {  // a refused SCHED_FIFO names itself
    std::fprintf(stderr, "bench_camera_acquisition: %s\n", e.what());
    return 1;
  }
  std::printf("%s\n", out.dump(2).c_str());
  return 0;
}
