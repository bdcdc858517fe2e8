#include "cell/camera/aravis_camera.hpp"

#include <dirent.h>
#include <netinet/in.h>
#include <pthread.h>
#include <sched.h>
#include <sys/socket.h>
#include <time.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <utility>

#include <arv.h>
#include <fmt/format.h>

// ThreadSanitizer builds (GCC defines __SANITIZE_THREAD__, Clang has the feature).
#if defined(__SANITIZE_THREAD__)
#define CELL_CAMERA_TSAN 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define CELL_CAMERA_TSAN 1
#endif
#endif
#ifdef CELL_CAMERA_TSAN
#include <sanitizer/tsan_interface.h>

#include <chrono>
#include <thread>
#endif

#include "camera_log.hpp"
#include "cell/camera/frame_stamps.hpp"
#include "cell/camera/frame_watchdog.hpp"
#include "cell/camera/pixel_format.hpp"

namespace cell::camera {

using plc_io::IoCode;
using plc_io::IoStatus;
using plc_io::TimeNs;

namespace {

// A read-back value may differ from the request by this much (cameras quantise exposure to line
// times and frame rates to clock dividers) before we call it a refusal.
constexpr double kReadBackRelativeTolerance = 0.02;
constexpr double kReadBackAbsoluteTolerance = 0.01;
// The stream socket's granted receive buffer is read from the kernel for the first frames only.
constexpr std::uint64_t kSocketProbeFrames = 3;

// Owns a GError for the length of one call.
class Error {
 public:
  Error() = default;
  Error(const Error&) = delete;
  Error& operator=(const Error&) = delete;
  ~Error() { g_clear_error(&error_); }
  GError** out() {
    g_clear_error(&error_);
    return &error_;
  }
  bool failed() const { return error_ != nullptr; }
  std::string message() const { return error_ ? error_->message : "no error"; }

 private:
  GError* error_ = nullptr;
};

// Aravis stamps ArvBuffer's system timestamp with g_get_real_time (CLOCK_REALTIME).
TimeNs realtime_now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<TimeNs>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

bool close_enough(double got, double wanted) {
  return std::abs(got - wanted) <=
         kReadBackRelativeTolerance * std::abs(wanted) + kReadBackAbsoluteTolerance;
}

// The camera's float settings all follow one pattern: is it offered, is the value in range, set
// it, read it back.
struct FloatSetting {
  const char* what;
  const char* unit;
  gboolean (*available)(ArvCamera*, GError**);
  void (*bounds)(ArvCamera*, double*, double*, GError**);
  void (*set)(ArvCamera*, double, GError**);
  double (*get)(ArvCamera*, GError**);
};

constexpr FloatSetting kExposure{"exposure time",
                                 "us",
                                 arv_camera_is_exposure_time_available,
                                 arv_camera_get_exposure_time_bounds,
                                 arv_camera_set_exposure_time,
                                 arv_camera_get_exposure_time};
constexpr FloatSetting kGain{"gain",
                             "dB",
                             arv_camera_is_gain_available,
                             arv_camera_get_gain_bounds,
                             arv_camera_set_gain,
                             arv_camera_get_gain};
constexpr FloatSetting kFrameRate{"frame rate",
                                  "Hz",
                                  arv_camera_is_frame_rate_available,
                                  arv_camera_get_frame_rate_bounds,
                                  arv_camera_set_frame_rate,
                                  arv_camera_get_frame_rate};

// Set from Aravis's heartbeat thread, read by the grabbing thread.
struct ControlLost {
  std::atomic<bool> lost{false};
  std::atomic<std::uint64_t> signals{0};
};

void on_control_lost(ArvDevice* /*device*/, gpointer user_data) {
  auto* flag = static_cast<ControlLost*>(user_data);
  flag->lost.store(true);
  flag->signals.fetch_add(1);
}

// Calls `use` with the process's UDP socket bound to `port`: Aravis does not expose its socket,
// so it is found among the process's descriptors. False when there is none.
template <class Use>
bool with_udp_socket(std::uint16_t port, Use use) {
  DIR* fds = ::opendir("/proc/self/fd");
  if (fds == nullptr) return false;
  bool found = false;
  while (const dirent* entry = ::readdir(fds)) {
    char* end = nullptr;
    const long fd = std::strtol(entry->d_name, &end, 10);
    if (end == entry->d_name || *end != '\0') continue;
    const int s = static_cast<int>(fd);
    sockaddr_in address{};
    socklen_t length = sizeof(address);
    if (::getsockname(s, reinterpret_cast<sockaddr*>(&address), &length) != 0 ||
        address.sin_family != AF_INET || ntohs(address.sin_port) != port)
      continue;
    int type = 0;
    socklen_t type_length = sizeof(type);
    if (::getsockopt(s, SOL_SOCKET, SO_TYPE, &type, &type_length) != 0 || type != SOCK_DGRAM)
      continue;
    use(s);
    found = true;
    break;
  }
  ::closedir(fds);
  return found;
}

// The receive buffer the kernel gave the UDP socket bound to `port` in this process, as
// getsockopt(SO_RCVBUF) reports it (Linux reports twice the bytes usable for data); -1 if none.
std::int64_t udp_receive_buffer_bytes(std::uint16_t port) {
  std::int64_t granted = -1;
  with_udp_socket(port, [&](int s) {
    int bytes = 0;
    socklen_t bytes_length = sizeof(bytes);
    if (::getsockopt(s, SOL_SOCKET, SO_RCVBUF, &bytes, &bytes_length) == 0) granted = bytes;
  });
  return granted;
}

// Aravis sizes the stream's socket only when the first frame arrives, so that frame's packets
// meet the system's default buffer (net.core.rmem_default: 208 KiB on Debian, less than a 640x480
// frame) and a stream thread held off for a moment loses some: size it before the first packet.
void size_udp_receive_buffer(std::uint16_t port, long bytes) {
  with_udp_socket(port, [&](int s) {
    const int b = static_cast<int>(std::min<long>(bytes, std::numeric_limits<int>::max() / 2));
    (void)::setsockopt(s, SOL_SOCKET, SO_RCVBUF, &b, sizeof(b));  // capped by rmem_max: stats show it
  });
}

// A buffer passes between Aravis's stream thread and ours through GLib's queues, whose futex locks
// live in a library built without ThreadSanitizer: TSan sees the stream thread's memcpy into the
// buffer and our reads of it, but not the queue between them, and reports a race that is not one.
// In TSan builds only, the hand-off is annotated both ways; elsewhere the annotations compile away.
//   Frame to us: Aravis 0.8 pushes a finished buffer onto its output queue first and calls the
//   stream callback (BUFFER_DONE) after, so our pop can come before the callback's release. Each
//   buffer carries a flag (its user data) that the callback raises after releasing; the grabbing
//   thread waits for it (briefly) before acquiring, so the acquire always follows the release.
//   Buffer back to Aravis: we release before pushing it back; the stream thread acquires when it
//   starts filling a buffer (START_BUFFER, which Aravis calls after taking it from the input queue
//   and before the first copy into it; it passes no buffer, so the stream itself is the address).
//   The same callback, when the stream thread starts (INIT), gives it its real-time priority.
class StreamHandOff {
 public:
  int thread_priority = 0;  // set before the stream is created
  std::string device;       // for the log

  static void on_stream_event(void* user_data, ArvStreamCallbackType type, [[maybe_unused]] ArvBuffer* buffer) {
    auto* self = static_cast<StreamHandOff*>(user_data);
    if (type == ARV_STREAM_CALLBACK_TYPE_INIT && self->thread_priority > 0) self->raise_priority();
#ifdef CELL_CAMERA_TSAN
    if (type == ARV_STREAM_CALLBACK_TYPE_START_BUFFER) __tsan_acquire(self);
    if (type == ARV_STREAM_CALLBACK_TYPE_BUFFER_DONE && buffer != nullptr) {
      __tsan_release(buffer);
      flag_of(buffer)->store(true, std::memory_order_relaxed);  // no ordering: the annotation is it
    }
#endif
  }

  static ArvBuffer* new_buffer(guint payload_bytes) {
#ifdef CELL_CAMERA_TSAN
    return arv_buffer_new_full(payload_bytes, nullptr, new std::atomic<bool>(false),
                               [](gpointer flag) { delete static_cast<std::atomic<bool>*>(flag); });
#else
    return arv_buffer_new_allocate(payload_bytes);
#endif
  }

  // After a pop, before reading the buffer.
  static void taken([[maybe_unused]] ArvBuffer* buffer) {
#ifdef CELL_CAMERA_TSAN
    // The callback runs right after the push, on a thread that is not waiting: a second is far more
    // than it needs. Past it, the acquire is done anyway (a report then would be a real finding).
    std::atomic<bool>& done = *flag_of(buffer);
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(1);
    while (!done.load(std::memory_order_relaxed) && std::chrono::steady_clock::now() < give_up)
      std::this_thread::yield();
    done.store(false, std::memory_order_relaxed);
    __tsan_acquire(buffer);
#endif
  }

  void raise_priority() const {
    sched_param sp{};
    sp.sched_priority = thread_priority;
    if (const int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp); e != 0)
      camera_log().warn("camera '{}': Aravis's stream thread at normal priority: SCHED_FIFO {} refused ({})", device,
                        thread_priority, std::strerror(e));
  }

  // Before pushing a buffer (back) to Aravis.
  void giving() {
#ifdef CELL_CAMERA_TSAN
    __tsan_release(this);
#endif
  }

 private:
#ifdef CELL_CAMERA_TSAN
  static std::atomic<bool>* flag_of(ArvBuffer* buffer) {
    return static_cast<std::atomic<bool>*>(const_cast<void*>(arv_buffer_get_user_data(buffer)));
  }
#endif
};

const char* buffer_status_name(ArvBufferStatus status) {
  switch (status) {
    case ARV_BUFFER_STATUS_TIMEOUT: return "timed out";
    case ARV_BUFFER_STATUS_MISSING_PACKETS: return "missing packets";
    case ARV_BUFFER_STATUS_WRONG_PACKET_ID: return "wrong packet id";
    case ARV_BUFFER_STATUS_SIZE_MISMATCH: return "size mismatch";
    case ARV_BUFFER_STATUS_ABORTED: return "aborted";
    case ARV_BUFFER_STATUS_FILLING: return "still filling";
    case ARV_BUFFER_STATUS_CLEARED: return "cleared";
    default: return "unknown status";
  }
}

}  // namespace

long kernel_rmem_max_bytes() {
  std::FILE* f = std::fopen("/proc/sys/net/core/rmem_max", "r");
  if (f == nullptr) return -1;
  long v = -1;
  if (std::fscanf(f, "%ld", &v) != 1) v = -1;
  std::fclose(f);
  return v;
}

StreamChoice choose_stream_reader(StreamReader wanted, long rmem_max_bytes, long payload_bytes,
                                  long socket_buffer_bytes) {
  const long asked = socket_buffer_bytes > 0
                         ? socket_buffer_bytes
                         : std::min<long>(kSocketFramesAsked * payload_bytes, 1L << 30);
  const long usable = rmem_max_bytes >= 0 ? std::min(asked, rmem_max_bytes) : -1;
  if (wanted == StreamReader::packet_ring)
    return {false, socket_buffer_bytes,
            "GigE stream through Aravis's packet ring where it may (camera.packet_socket: true), else its "
            "UDP socket"};
  if (wanted == StreamReader::udp_socket)
    return {true, asked,
            fmt::format("GigE stream through a UDP socket (camera.packet_socket: false), receive buffer of {} "
                        "bytes asked, {} frames of {} bytes; the kernel allows {}",
                        asked, asked / std::max(1L, payload_bytes), payload_bytes,
                        rmem_max_bytes >= 0 ? std::to_string(rmem_max_bytes) : std::string("an unknown size"))};
  if (usable >= kSocketFramesNeeded * payload_bytes)
    return {true, asked,
            fmt::format("GigE stream through a UDP socket (camera.packet_socket: auto): a receive buffer of {} "
                        "bytes holds {} frames of {} bytes (net.core.rmem_max {})",
                        usable, usable / std::max(1L, payload_bytes), payload_bytes, rmem_max_bytes)};
  return {false, socket_buffer_bytes,
          fmt::format("GigE stream through Aravis's packet ring (camera.packet_socket: auto), which holds each "
                      "frame up to 5 ms: a UDP socket's buffer would hold fewer than {} frames of {} bytes "
                      "(net.core.rmem_max {}); raise it to at least {} for the socket",
                      kSocketFramesNeeded, payload_bytes,
                      rmem_max_bytes >= 0 ? std::to_string(rmem_max_bytes) : std::string("unknown"),
                      kSocketFramesNeeded * payload_bytes)};
}


const char* to_string(TriggerMode mode) {
  switch (mode) {
    case TriggerMode::free_running: return "free_running";
    case TriggerMode::software: return "software";
    case TriggerMode::hardware: return "hardware";
  }
  return "?";
}

std::string check_config(const AravisCameraConfig& c) {
  if (find_pixel_format(c.pixel_format) == nullptr)
    return fmt::format("pixel_format: expected one of {}, got '{}'", supported_pixel_format_names(),
                       c.pixel_format);
  if (c.width <= 0) return fmt::format("width: expected > 0 pixels, got {}", c.width);
  if (c.height <= 0) return fmt::format("height: expected > 0 pixels, got {}", c.height);
  if (c.offset_x < 0) return fmt::format("offset_x: expected >= 0 pixels, got {}", c.offset_x);
  if (c.offset_y < 0) return fmt::format("offset_y: expected >= 0 pixels, got {}", c.offset_y);
  if (!(c.frame_rate_hz > 0.0))
    return fmt::format("frame_rate_hz: expected > 0, got {}", c.frame_rate_hz);
  if (!(c.exposure_time_us > 0.0))
    return fmt::format("exposure_time_us: expected > 0, got {}", c.exposure_time_us);
  if (!std::isfinite(c.gain_db)) return "gain_db: expected a finite number";
  if (c.trigger == TriggerMode::hardware && c.trigger_source.empty())
    return "trigger_source: expected the camera's trigger input (e.g. Line0) for trigger hardware";
  if (c.buffer_count < 2) return fmt::format("buffer_count: expected >= 2, got {}", c.buffer_count);
  if (c.frame_timeout <= 0) return "frame_timeout: expected > 0 ms";
  if (c.receive_latency < 0) return "receive_latency: expected >= 0 ms";
  if (c.stream_thread_priority < 0 || c.stream_thread_priority > 99)
    return fmt::format("stream_thread_priority: expected 0 (normal) or a SCHED_FIFO priority 1..99, got {}",
                       c.stream_thread_priority);
  if (c.socket_buffer_bytes < 0)
    return fmt::format("socket_buffer_bytes: expected >= 0 (0 = automatic), got {}",
                       c.socket_buffer_bytes);
  if (c.packet_size_bytes != 0 && (c.packet_size_bytes < 576 || c.packet_size_bytes > 65000))
    return fmt::format("packet_size_bytes: expected 0 (negotiated) or 576..65000, got {}",
                       c.packet_size_bytes);
  return {};
}

struct AravisCamera::Impl {
  Impl(AravisCameraConfig c, plc_io::Clock& k)
      : config(std::move(c)),
        format(*find_pixel_format(config.pixel_format)),
        clock(k),
        watchdog(config.frame_timeout) {}

  AravisCameraConfig config;
  const PixelFormat& format;
  plc_io::Clock& clock;
  ArvCamera* camera = nullptr;
  ArvStream* stream = nullptr;
  gulong lost_handler = 0;
  ControlLost control;
  StreamHandOff hand_off;  // the stream callback's data: lives as long as the stream
  FrameWatchdog watchdog;
  bool trigger_pending = false;  // software trigger sent, its frame not yet here
  BlockIdUnwrapper block_ids;
  bool have_sequence = false;
  std::uint64_t last_sequence = 0;
  DeviceClockMapper device_clock;
  CameraStats stats;          // counters kept here; the stream's are added by stream_stats()
  CameraStats closed_stream;  // the stream counters of streams already closed
  BufferFailures failures;
  std::uint64_t frames_since_open = 0;
  CameraInfo info;
  std::string description;

  std::string label() const {
    return config.device_id.empty() ? std::string("first found") : config.device_id;
  }
  IoStatus refuse(IoCode code, const std::string& why) const {
    return IoStatus::fail(code, fmt::format("camera '{}': {}", label(), why));
  }

  IoStatus create_camera();
  IoStatus set_pixel_format();
  IoStatus set_region();
  IoStatus set_float(const FloatSetting& s, double value);
  IoStatus set_acquisition_mode();
  IoStatus start_stream();
  void configure_gv_stream(long socket_buffer_bytes);
  IoStatus configure_and_start();
  void release();

  void add_stream_stats(CameraStats& into) const;
  void probe_socket_buffer();
  void note_sequence(std::uint64_t sequence);
  IoStatus drop(ArvBuffer* buffer, ArvBufferStatus status);
  IoStatus deliver(ArvBuffer* buffer, Frame& out);
  IoStatus silence_or_timeout(TimeNs timeout);
  TimeNs watch_deadline() const;
  TimeNs exposure_time(ArvBuffer* buffer);
};

IoStatus AravisCamera::Impl::create_camera() {
  Error error;
  camera =
      arv_camera_new(config.device_id.empty() ? nullptr : config.device_id.c_str(), error.out());
  if (camera == nullptr) {
    const std::string what = config.device_id.empty()
                                 ? std::string("no camera found on any interface")
                                 : fmt::format("no camera with id '{}' found", config.device_id);
    return IoStatus::fail(IoCode::unavailable,
                          fmt::format("{} (Aravis: {})", what, error.message()));
  }
  ArvDevice* device = arv_camera_get_device(camera);
  lost_handler =
      g_signal_connect_data(device, "control-lost", reinterpret_cast<GCallback>(&on_control_lost),
                            &control, nullptr, GConnectFlags{});
  const char* vendor = arv_camera_get_vendor_name(camera, nullptr);
  const char* model = arv_camera_get_model_name(camera, nullptr);
  const char* serial = arv_camera_get_device_serial_number(camera, nullptr);
  description = fmt::format("{} {} serial {}", vendor ? vendor : "?", model ? model : "?",
                            serial ? serial : "?");
  return IoStatus::success();
}

IoStatus AravisCamera::Impl::set_pixel_format() {
  Error error;
  guint n = 0;
  gint64* formats = arv_camera_dup_available_pixel_formats(camera, &n, error.out());
  if (error.failed())
    return refuse(IoCode::hardware, "cannot list pixel formats: " + error.message());
  const bool offered =
      std::find(formats, formats + n, static_cast<gint64>(format.pfnc)) != formats + n;
  g_free(formats);
  if (!offered)
    return refuse(IoCode::config, fmt::format("does not offer pixel format {}", format.name));
  arv_camera_set_pixel_format(camera, format.pfnc, error.out());
  if (error.failed())
    return refuse(IoCode::config,
                  fmt::format("refused pixel format {}: {}", format.name, error.message()));
  return IoStatus::success();
}

IoStatus AravisCamera::Impl::set_region() {
  Error error;
  gint min_w = 0, max_w = 0, min_h = 0, max_h = 0;
  arv_camera_get_width_bounds(camera, &min_w, &max_w, error.out());
  if (!error.failed()) arv_camera_get_height_bounds(camera, &min_h, &max_h, error.out());
  if (error.failed())
    return refuse(IoCode::hardware, "cannot read region bounds: " + error.message());
  if (config.width < min_w || config.width > max_w || config.height < min_h ||
      config.height > max_h) {
    return refuse(IoCode::config,
                  fmt::format("region {}x{} is outside its range {}..{} x {}..{}", config.width,
                              config.height, min_w, max_w, min_h, max_h));
  }
  arv_camera_set_region(camera, config.offset_x, config.offset_y, config.width, config.height,
                        error.out());
  if (error.failed()) return refuse(IoCode::config, "refused region: " + error.message());
  gint x = 0, y = 0, w = 0, h = 0;
  arv_camera_get_region(camera, &x, &y, &w, &h, error.out());
  if (error.failed()) return refuse(IoCode::hardware, "cannot read region: " + error.message());
  if (x != config.offset_x || y != config.offset_y || w != config.width || h != config.height) {
    return refuse(
        IoCode::config,
        fmt::format("asked for region {}x{} at ({}, {}) but set {}x{} at ({}, {})", config.width,
                    config.height, config.offset_x, config.offset_y, w, h, x, y));
  }
  return IoStatus::success();
}

IoStatus AravisCamera::Impl::set_float(const FloatSetting& s, double value) {
  Error error;
  const bool available = s.available(camera, error.out());
  if (error.failed() || !available)
    return refuse(IoCode::config, fmt::format("has no {} control", s.what));
  double min = 0.0, max = 0.0;
  s.bounds(camera, &min, &max, error.out());
  if (error.failed())
    return refuse(IoCode::hardware,
                  fmt::format("cannot read {} range: {}", s.what, error.message()));
  if (value < min || value > max) {
    return refuse(IoCode::config, fmt::format("{} {} {} is outside its range {} .. {} {}", s.what,
                                              value, s.unit, min, max, s.unit));
  }
  s.set(camera, value, error.out());
  if (error.failed())
    return refuse(IoCode::config,
                  fmt::format("refused {} {} {}: {}", s.what, value, s.unit, error.message()));
  const double got = s.get(camera, error.out());
  if (error.failed() || !close_enough(got, value)) {
    return refuse(IoCode::config, fmt::format("asked for {} {} {} but it set {} {}", s.what, value,
                                              s.unit, got, s.unit));
  }
  return IoStatus::success();
}

// Continuous acquisition, auto exposure and gain off (a camera left otherwise by another program
// would drift), and the trigger asked for: none, Software, or a hardware line.
IoStatus AravisCamera::Impl::set_acquisition_mode() {
  Error error;
  if (arv_camera_is_exposure_auto_available(camera, nullptr))
    arv_camera_set_exposure_time_auto(camera, ARV_AUTO_OFF, error.out());
  if (!error.failed() && arv_camera_is_gain_auto_available(camera, nullptr))
    arv_camera_set_gain_auto(camera, ARV_AUTO_OFF, error.out());
  const bool has_trigger = arv_camera_is_feature_available(camera, "TriggerMode", nullptr);
  if (!error.failed() && has_trigger) arv_camera_clear_triggers(camera, error.out());
  if (!error.failed())
    arv_camera_set_acquisition_mode(camera, ARV_ACQUISITION_MODE_CONTINUOUS, error.out());
  if (error.failed())
    return refuse(IoCode::config, "refused continuous acquisition: " + error.message());
  if (config.trigger == TriggerMode::free_running) return IoStatus::success();
  if (!has_trigger) return refuse(IoCode::config, "has no trigger (TriggerMode)");
  const char* source =
      config.trigger == TriggerMode::software ? "Software" : config.trigger_source.c_str();
  if (config.trigger == TriggerMode::software &&
      !arv_camera_is_software_trigger_supported(camera, nullptr))
    return refuse(IoCode::config, "has no software trigger");
  arv_camera_set_trigger(camera, source, error.out());
  if (error.failed())
    return refuse(IoCode::config,
                  fmt::format("refused trigger source '{}': {}", source, error.message()));
  return IoStatus::success();
}

void AravisCamera::Impl::configure_gv_stream(long socket_buffer_bytes) {
  if (!ARV_IS_GV_STREAM(stream)) return;
  if (socket_buffer_bytes > 0) {
    g_object_set(stream, "socket-buffer", ARV_GV_STREAM_SOCKET_BUFFER_FIXED, "socket-buffer-size",
                 static_cast<gint>(socket_buffer_bytes), nullptr);
  }
  g_object_set(stream, "packet-resend",
               config.packet_resend ? ARV_GV_STREAM_PACKET_RESEND_ALWAYS
                                    : ARV_GV_STREAM_PACKET_RESEND_NEVER,
               nullptr);
}

IoStatus AravisCamera::Impl::start_stream() {
  Error error;
  if (config.packet_size_bytes > 0 && arv_camera_is_gv_device(camera)) {
    arv_camera_gv_set_packet_size(camera, config.packet_size_bytes, error.out());
    if (error.failed())
      return refuse(IoCode::config, fmt::format("refused packet size {} bytes: {}",
                                                config.packet_size_bytes, error.message()));
  }
  hand_off.thread_priority = config.stream_thread_priority;
  hand_off.device = label();
  const guint payload = arv_camera_get_payload(camera, error.out());
  if (error.failed() || payload == 0)
    return refuse(IoCode::hardware, "cannot read payload size: " + error.message());
  StreamChoice reader;
  if (arv_camera_is_gv_device(camera)) {
    reader = choose_stream_reader(config.packet_socket, kernel_rmem_max_bytes(), static_cast<long>(payload),
                                  config.socket_buffer_bytes);
    camera_log().info("camera '{}': {}", label(), reader.why);
    if (reader.udp_socket)
      arv_camera_gv_set_stream_options(camera, ARV_GV_STREAM_OPTION_PACKET_SOCKET_DISABLED);
  }
  stream = arv_camera_create_stream(camera, &StreamHandOff::on_stream_event, &hand_off, error.out());
  if (stream == nullptr)
    return refuse(IoCode::hardware, "cannot create stream: " + error.message());
  configure_gv_stream(reader.socket_buffer_bytes);
  if (reader.udp_socket && reader.socket_buffer_bytes > 0 && ARV_IS_GV_STREAM(stream))
    size_udp_receive_buffer(arv_gv_stream_get_port(ARV_GV_STREAM(stream)), reader.socket_buffer_bytes);
  for (int i = 0; i < config.buffer_count; ++i) {
    ArvBuffer* buffer = StreamHandOff::new_buffer(payload);
    hand_off.giving();
    arv_stream_push_buffer(stream, buffer);
  }
  arv_camera_start_acquisition(camera, error.out());
  if (error.failed())
    return refuse(IoCode::hardware, "cannot start acquisition: " + error.message());
  if (arv_camera_is_gv_device(camera))
    stats.packet_size_bytes = arv_camera_gv_get_packet_size(camera, nullptr);
  stats.socket_buffer_requested_bytes = reader.socket_buffer_bytes;
  return IoStatus::success();
}

// Exposure before frame rate: on most cameras the frame rate range depends on exposure and region.
// A triggered camera may refuse a frame rate (its rate is the trigger's): it is then left alone.
IoStatus AravisCamera::Impl::configure_and_start() {
  IoStatus s = set_pixel_format();
  if (s.ok()) s = set_region();
  if (s.ok()) s = set_acquisition_mode();
  if (s.ok()) s = set_float(kExposure, config.exposure_time_us);
  if (s.ok()) s = set_float(kGain, config.gain_db);
  if (s.ok() && config.trigger == TriggerMode::free_running)
    s = set_float(kFrameRate, config.frame_rate_hz);
  if (s.ok()) {
    info.width = config.width;
    info.height = config.height;
    info.frame_rate_hz = config.trigger == TriggerMode::free_running
                             ? arv_camera_get_frame_rate(camera, nullptr)
                             : config.frame_rate_hz;
  }
  if (s.ok()) s = start_stream();
  return s;
}

void AravisCamera::Impl::add_stream_stats(CameraStats& into) const {
  if (stream == nullptr) return;
  guint64 completed = 0, failures_n = 0, underruns = 0;
  arv_stream_get_statistics(stream, &completed, &failures_n, &underruns);
  into.stream_completed += completed;
  into.stream_failed += failures_n;
  into.stream_underruns += underruns;
  if (!ARV_IS_GV_STREAM(stream)) return;
  into.packets_received += arv_stream_get_info_uint64_by_name(stream, "n_received_packets");
  into.packets_missing += arv_stream_get_info_uint64_by_name(stream, "n_missing_packets");
  into.packets_resent += arv_stream_get_info_uint64_by_name(stream, "n_resent_packets");
  into.resend_requests += arv_stream_get_info_uint64_by_name(stream, "n_resend_requests");
}

void AravisCamera::Impl::release() {
  // Every command to a camera that is gone costs Aravis 5 retries x 500 ms; after control-lost
  // or a watchdog trip the camera is presumed gone, so do not ask it to stop.
  if (camera != nullptr && stream != nullptr && !control.lost.load() && !watchdog.tripped()) {
    Error ignored;
    arv_camera_stop_acquisition(camera, ignored.out());
  }
  if (stream != nullptr) {
    add_stream_stats(closed_stream);
    g_object_unref(stream);  // joins the stream thread
    stream = nullptr;
  }
  if (camera != nullptr) {
    if (lost_handler != 0) g_signal_handler_disconnect(arv_camera_get_device(camera), lost_handler);
    lost_handler = 0;
    g_object_unref(camera);  // joins the heartbeat thread with the device
    camera = nullptr;
  }
  description.clear();
  trigger_pending = false;
}

// Aravis sizes the stream socket when the first frames arrive; after that it stays.
void AravisCamera::Impl::probe_socket_buffer() {
  if (stream != nullptr && ARV_IS_GV_STREAM(stream))
    stats.socket_buffer_granted_bytes =
        udp_receive_buffer_bytes(arv_gv_stream_get_port(ARV_GV_STREAM(stream)));
}

// Frames the camera numbered but that never reached us (no free buffer, lost leader) show as gaps.
void AravisCamera::Impl::note_sequence(std::uint64_t sequence) {
  if (have_sequence && sequence > last_sequence + 1) stats.frames_missed += sequence - last_sequence - 1;
  have_sequence = true;
  last_sequence = std::max(last_sequence, sequence);
}

IoStatus AravisCamera::Impl::drop(ArvBuffer* buffer, ArvBufferStatus status) {
  switch (status) {
    case ARV_BUFFER_STATUS_TIMEOUT: ++failures.timeout; break;
    case ARV_BUFFER_STATUS_MISSING_PACKETS: ++failures.missing_packets; break;
    case ARV_BUFFER_STATUS_WRONG_PACKET_ID: ++failures.wrong_packet_id; break;
    case ARV_BUFFER_STATUS_SIZE_MISMATCH: ++failures.size_mismatch; break;
    case ARV_BUFFER_STATUS_ABORTED: ++failures.aborted; break;
    default: ++failures.other; break;
  }
  ++stats.frames_corrupt;
  const guint64 frame_id = arv_buffer_get_frame_id(buffer);
  if (frame_id != 0) note_sequence(block_ids.next(frame_id));
  return refuse(kCorruptFrame, fmt::format("frame {} incomplete ({}): dropped", frame_id,
                                           buffer_status_name(status)));
}

// Both sources end at a receive time on the cell's clock; the camera's clock only removes the
// network's jitter from it (DeviceClockMapper), so the same latency correction applies to both.
TimeNs AravisCamera::Impl::exposure_time(ArvBuffer* buffer) {
  const TimeNs now = clock.now();
  const auto system_ns = static_cast<TimeNs>(arv_buffer_get_system_timestamp(buffer));
  TimeNs received = now - std::max<TimeNs>(0, realtime_now_ns() - system_ns);
  const auto device_ns = static_cast<TimeNs>(arv_buffer_get_timestamp(buffer));
  if (config.timestamp_source == TimestampSource::device && device_ns != 0)
    received = std::min(received, device_clock.map(device_ns, received));
  const auto half_exposure = static_cast<TimeNs>(config.exposure_time_us * 500.0);
  return received - config.receive_latency - half_exposure;
}

// Converts a complete buffer into the Frame; the caller pushes it back to Aravis right after.
IoStatus AravisCamera::Impl::deliver(ArvBuffer* buffer, Frame& out) {
  const ArvBufferPayloadType payload = arv_buffer_get_payload_type(buffer);
  const bool image = payload == ARV_BUFFER_PAYLOAD_TYPE_IMAGE ||
                     payload == ARV_BUFFER_PAYLOAD_TYPE_EXTENDED_CHUNK_DATA;
  const std::uint64_t sequence = block_ids.next(arv_buffer_get_frame_id(buffer));
  // The loop takes frames in exposure order: one that completed after a newer one is too late.
  if (block_ids.last_was_late()) {
    ++failures.late;
    ++stats.frames_corrupt;
    return refuse(kCorruptFrame, fmt::format("frame {} arrived after a newer one: dropped",
                                             arv_buffer_get_frame_id(buffer)));
  }
  note_sequence(sequence);
  const int w = image ? arv_buffer_get_image_width(buffer) : 0;
  const int h = image ? arv_buffer_get_image_height(buffer) : 0;
  gint x_padding = 0, y_padding = 0;
  if (image) arv_buffer_get_image_padding(buffer, &x_padding, &y_padding);
  size_t size = 0;
  const auto* data =
      image ? static_cast<const std::uint8_t*>(arv_buffer_get_image_data(buffer, &size)) : nullptr;
  std::string why;
  if (!image || arv_buffer_get_image_pixel_format(buffer) != format.pfnc || w != info.width ||
      h != info.height ||
      !convert_to_mono8(format, data, size, w, h,
                        row_bytes(format, w) + static_cast<std::size_t>(std::max(0, x_padding)),
                        out.image, why)) {
    ++failures.wrong_format;
    ++stats.frames_corrupt;
    return refuse(kCorruptFrame,
                  fmt::format("sent a frame that is not the {}x{} {} image asked for{}: dropped",
                              info.width, info.height, format.name, why.empty() ? "" : " (" + why + ")"));
  }
  out.sequence = sequence;
  out.exposure = exposure_time(buffer);
  ++stats.frames_delivered;
  return IoStatus::success();
}

// Silence is watched while frames are expected: always, except under a software trigger with no
// trigger unanswered.
TimeNs AravisCamera::Impl::watch_deadline() const {
  const bool watching = config.trigger != TriggerMode::software || trigger_pending;
  return watching && !watchdog.tripped() ? watchdog.deadline() : plc_io::TimeNs{INT64_MAX};
}

IoStatus AravisCamera::Impl::silence_or_timeout(TimeNs timeout) {
  ++stats.grab_timeouts;
  const TimeNs now = clock.now();
  const bool watching = config.trigger != TriggerMode::software || trigger_pending;
  if (watching && watchdog.check(now))
    return IoStatus::fail(IoCode::timeout, silence_message(label(), watchdog.silent_for(now)));
  return refuse(IoCode::timeout,
                fmt::format("no frame within {:.0f} ms", plc_io::ms_from_ns(timeout)));
}

AravisCamera::AravisCamera(AravisCameraConfig config, plc_io::Clock& clock) {
  if (const std::string problem = check_config(config); !problem.empty())
    throw std::invalid_argument("camera.aravis." + problem);
  impl_ = std::make_unique<Impl>(std::move(config), clock);
  impl_->info.width = impl_->config.width;
  impl_->info.height = impl_->config.height;
  impl_->info.frame_rate_hz = impl_->config.frame_rate_hz;
}

AravisCamera::~AravisCamera() { close(); }

std::string AravisCamera::name() const { return "aravis:" + impl_->label(); }

IoStatus AravisCamera::open() {
  Impl& m = *impl_;
  m.release();
  m.control.lost.store(false);
  m.block_ids.reset();
  m.have_sequence = false;
  m.device_clock.reset();
  IoStatus s = m.create_camera();
  if (s.ok()) s = m.configure_and_start();
  if (!s.ok()) {
    m.release();
    return s;
  }
  m.watchdog.restart(m.clock.now());
  m.frames_since_open = 0;
  ++m.stats.opens;
  return s;
}

void AravisCamera::close() { impl_->release(); }

CameraInfo AravisCamera::info() const { return impl_->info; }

std::string AravisCamera::device_description() const { return impl_->description; }

AravisCamera::BufferFailures AravisCamera::buffer_failures() const { return impl_->failures; }

std::uint64_t AravisCamera::control_lost_signals() const { return impl_->control.signals.load(); }

CameraStats AravisCamera::stats() const {
  const Impl& m = *impl_;
  CameraStats c = m.stats;
  c.watchdog_trips = m.watchdog.trips();
  c.connected = m.stream != nullptr && !m.control.lost.load();
  c.stream_completed += m.closed_stream.stream_completed;
  c.stream_failed += m.closed_stream.stream_failed;
  c.stream_underruns += m.closed_stream.stream_underruns;
  c.packets_received += m.closed_stream.packets_received;
  c.packets_missing += m.closed_stream.packets_missing;
  c.packets_resent += m.closed_stream.packets_resent;
  c.resend_requests += m.closed_stream.resend_requests;
  m.add_stream_stats(c);
  return c;
}

IoStatus AravisCamera::software_trigger() {
  Impl& m = *impl_;
  if (m.camera == nullptr) return m.refuse(IoCode::not_open, "not open");
  if (m.config.trigger != TriggerMode::software)
    return m.refuse(IoCode::config, fmt::format("software trigger with trigger {} configured",
                                                to_string(m.config.trigger)));
  Error error;
  arv_camera_software_trigger(m.camera, error.out());
  if (error.failed()) return m.refuse(IoCode::hardware, "software trigger failed: " + error.message());
  // Silence is counted from the first unanswered trigger.
  if (!m.trigger_pending) m.watchdog.restart(m.clock.now());
  m.trigger_pending = true;
  return IoStatus::success();
}

IoStatus AravisCamera::grab(Frame& out, TimeNs timeout) {
  Impl& m = *impl_;
  if (m.stream == nullptr) return m.refuse(IoCode::not_open, "not open");
  const TimeNs deadline = m.clock.now() + std::max<TimeNs>(0, timeout);
  while (!m.control.lost.load()) {
    // Wake at the watchdog deadline too, so a silence is reported when it happens.
    const TimeNs wake = std::min(deadline, m.watch_deadline());
    const TimeNs remaining = wake - m.clock.now();
    // With no time left, still take a frame that is already waiting.
    ArvBuffer* buffer =
        remaining > 0 ? arv_stream_timeout_pop_buffer(
                            m.stream, static_cast<guint64>(std::max<TimeNs>(1, remaining / 1000)))
                      : arv_stream_try_pop_buffer(m.stream);
    if (buffer == nullptr) {
      if (remaining <= 0) break;
      continue;
    }
    StreamHandOff::taken(buffer);
    const ArvBufferStatus status = arv_buffer_get_status(buffer);
    const IoStatus result =
        status == ARV_BUFFER_STATUS_SUCCESS ? m.deliver(buffer, out) : m.drop(buffer, status);
    m.hand_off.giving();
    arv_stream_push_buffer(m.stream, buffer);
    if (result.ok()) {
      m.watchdog.frame_arrived(m.clock.now());
      m.trigger_pending = false;
      if (++m.frames_since_open <= kSocketProbeFrames) m.probe_socket_buffer();
    }
    return result;
  }
  if (m.control.lost.load())
    return m.refuse(IoCode::unavailable, "lost control of the camera (heartbeat failed)");
  return m.silence_or_timeout(timeout);
}

}  // namespace cell::camera
