#include "cell/camera/aravis_camera.hpp"

#include <time.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <utility>

#include <arv.h>
#include <fmt/format.h>

#include "cell/camera/frame_stamps.hpp"
#include "cell/camera/frame_watchdog.hpp"

namespace cell::camera {

using plc_io::IoCode;
using plc_io::IoStatus;
using plc_io::TimeNs;

namespace {

// A read-back value may differ from the request by this much (cameras quantise exposure to line
// times and frame rates to clock dividers) before we call it a refusal.
constexpr double kReadBackRelativeTolerance = 0.02;
constexpr double kReadBackAbsoluteTolerance = 0.01;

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
  return std::abs(got - wanted) <= kReadBackRelativeTolerance * std::abs(wanted) +
                                        kReadBackAbsoluteTolerance;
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

constexpr FloatSetting kExposure{"exposure time", "us", arv_camera_is_exposure_time_available,
                                 arv_camera_get_exposure_time_bounds,
                                 arv_camera_set_exposure_time, arv_camera_get_exposure_time};
constexpr FloatSetting kGain{"gain", "dB", arv_camera_is_gain_available,
                             arv_camera_get_gain_bounds, arv_camera_set_gain,
                             arv_camera_get_gain};
constexpr FloatSetting kFrameRate{"frame rate", "Hz", arv_camera_is_frame_rate_available,
                                  arv_camera_get_frame_rate_bounds, arv_camera_set_frame_rate,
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

}  // namespace

std::string check_config(const AravisCameraConfig& c) {
  if (c.width <= 0) return fmt::format("width: expected > 0 pixels, got {}", c.width);
  if (c.height <= 0) return fmt::format("height: expected > 0 pixels, got {}", c.height);
  if (c.offset_x < 0) return fmt::format("offset_x: expected >= 0 pixels, got {}", c.offset_x);
  if (c.offset_y < 0) return fmt::format("offset_y: expected >= 0 pixels, got {}", c.offset_y);
  if (!(c.frame_rate_hz > 0.0))
    return fmt::format("frame_rate_hz: expected > 0, got {}", c.frame_rate_hz);
  if (!(c.exposure_time_us > 0.0))
    return fmt::format("exposure_time_us: expected > 0, got {}", c.exposure_time_us);
  if (!std::isfinite(c.gain_db)) return "gain_db: expected a finite number";
  if (c.buffer_count < 2) return fmt::format("buffer_count: expected >= 2, got {}", c.buffer_count);
  if (c.frame_timeout <= 0) return "frame_timeout: expected > 0 ms";
  if (c.receive_latency < 0) return "receive_latency: expected >= 0 ms";
  return {};
}

struct AravisCamera::Impl {
  Impl(AravisCameraConfig c, plc_io::Clock& k)
      : config(std::move(c)), clock(k), watchdog(config.frame_timeout) {}

  AravisCameraConfig config;
  plc_io::Clock& clock;
  ArvCamera* camera = nullptr;
  ArvStream* stream = nullptr;
  gulong lost_handler = 0;
  ControlLost control;
  FrameWatchdog watchdog;
  BlockIdUnwrapper block_ids;
  DeviceClockMapper device_clock;
  AravisCounters counters;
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
  IoStatus set_free_running();
  IoStatus start_stream();
  IoStatus configure_and_start();
  void release();

  IoStatus deliver(ArvBuffer* buffer, Frame& out);
  void count_incomplete(ArvBufferStatus status);
  TimeNs exposure_time(ArvBuffer* buffer);
};

IoStatus AravisCamera::Impl::create_camera() {
  Error error;
  camera = arv_camera_new(config.device_id.empty() ? nullptr : config.device_id.c_str(),
                          error.out());
  if (camera == nullptr) {
    const std::string what = config.device_id.empty()
                                 ? std::string("no camera found on any interface")
                                 : fmt::format("no camera with id '{}' found", config.device_id);
    return IoStatus::fail(IoCode::unavailable,
                          fmt::format("{} (Aravis: {})", what, error.message()));
  }
  ArvDevice* device = arv_camera_get_device(camera);
  lost_handler = g_signal_connect_data(device, "control-lost",
                                       reinterpret_cast<GCallback>(&on_control_lost), &control,
                                       nullptr, GConnectFlags{});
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
  if (error.failed()) return refuse(IoCode::hardware, "cannot list pixel formats: " + error.message());
  const bool has_mono8 =
      std::find(formats, formats + n, static_cast<gint64>(ARV_PIXEL_FORMAT_MONO_8)) != formats + n;
  g_free(formats);
  if (!has_mono8) return refuse(IoCode::config, "does not offer pixel format Mono8");
  arv_camera_set_pixel_format(camera, ARV_PIXEL_FORMAT_MONO_8, error.out());
  if (error.failed()) return refuse(IoCode::config, "refused pixel format Mono8: " + error.message());
  return IoStatus::success();
}

IoStatus AravisCamera::Impl::set_region() {
  Error error;
  gint min_w = 0, max_w = 0, min_h = 0, max_h = 0;
  arv_camera_get_width_bounds(camera, &min_w, &max_w, error.out());
  if (!error.failed()) arv_camera_get_height_bounds(camera, &min_h, &max_h, error.out());
  if (error.failed()) return refuse(IoCode::hardware, "cannot read region bounds: " + error.message());
  if (config.width < min_w || config.width > max_w || config.height < min_h ||
      config.height > max_h) {
    return refuse(IoCode::config, fmt::format("region {}x{} is outside its range {}..{} x {}..{}",
                                              config.width, config.height, min_w, max_w, min_h,
                                              max_h));
  }
  arv_camera_set_region(camera, config.offset_x, config.offset_y, config.width, config.height,
                        error.out());
  if (error.failed()) return refuse(IoCode::config, "refused region: " + error.message());
  gint x = 0, y = 0, w = 0, h = 0;
  arv_camera_get_region(camera, &x, &y, &w, &h, error.out());
  if (error.failed()) return refuse(IoCode::hardware, "cannot read region: " + error.message());
  if (x != config.offset_x || y != config.offset_y || w != config.width || h != config.height) {
    return refuse(IoCode::config,
                  fmt::format("asked for region {}x{} at ({}, {}) but set {}x{} at ({}, {})",
                              config.width, config.height, config.offset_x, config.offset_y, w, h,
                              x, y));
  }
  return IoStatus::success();
}

IoStatus AravisCamera::Impl::set_float(const FloatSetting& s, double value) {
  Error error;
  const bool available = s.available(camera, error.out());
  if (error.failed() || !available) return refuse(IoCode::config, fmt::format("has no {} control", s.what));
  double min = 0.0, max = 0.0;
  s.bounds(camera, &min, &max, error.out());
  if (error.failed())
    return refuse(IoCode::hardware, fmt::format("cannot read {} range: {}", s.what, error.message()));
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
    return refuse(IoCode::config,
                  fmt::format("asked for {} {} {} but it set {} {}", s.what, value, s.unit, got, s.unit));
  }
  return IoStatus::success();
}

// A camera left in trigger mode (or with auto exposure) by another program would stay silent or
// drift; the cell wants it free-running with the configured exposure.
IoStatus AravisCamera::Impl::set_free_running() {
  Error error;
  if (arv_camera_is_exposure_auto_available(camera, nullptr))
    arv_camera_set_exposure_time_auto(camera, ARV_AUTO_OFF, error.out());
  if (!error.failed() && arv_camera_is_gain_auto_available(camera, nullptr))
    arv_camera_set_gain_auto(camera, ARV_AUTO_OFF, error.out());
  if (!error.failed() && arv_camera_is_feature_available(camera, "TriggerMode", nullptr))
    arv_camera_clear_triggers(camera, error.out());
  if (!error.failed()) arv_camera_set_acquisition_mode(camera, ARV_ACQUISITION_MODE_CONTINUOUS, error.out());
  if (error.failed())
    return refuse(IoCode::config, "refused free-running acquisition: " + error.message());
  return IoStatus::success();
}

IoStatus AravisCamera::Impl::start_stream() {
  Error error;
  stream = arv_camera_create_stream(camera, nullptr, nullptr, error.out());
  if (stream == nullptr) return refuse(IoCode::hardware, "cannot create stream: " + error.message());
  const guint payload = arv_camera_get_payload(camera, error.out());
  if (error.failed() || payload == 0)
    return refuse(IoCode::hardware, "cannot read payload size: " + error.message());
  for (int i = 0; i < config.buffer_count; ++i)
    arv_stream_push_buffer(stream, arv_buffer_new_allocate(payload));
  arv_camera_start_acquisition(camera, error.out());
  if (error.failed()) return refuse(IoCode::hardware, "cannot start acquisition: " + error.message());
  return IoStatus::success();
}

// Exposure before frame rate: on most cameras the frame rate range depends on exposure and region.
IoStatus AravisCamera::Impl::configure_and_start() {
  IoStatus s = set_pixel_format();
  if (s.ok()) s = set_region();
  if (s.ok()) s = set_free_running();
  if (s.ok()) s = set_float(kExposure, config.exposure_time_us);
  if (s.ok()) s = set_float(kGain, config.gain_db);
  if (s.ok()) s = set_float(kFrameRate, config.frame_rate_hz);
  if (s.ok()) {
    info.width = config.width;
    info.height = config.height;
    info.frame_rate_hz = arv_camera_get_frame_rate(camera, nullptr);
  }
  if (s.ok()) s = start_stream();
  return s;
}

void AravisCamera::Impl::release() {
  // Every command to a camera that is gone costs Aravis 5 retries x 500 ms; after control-lost
  // the camera is not ours to command anyway, so do not ask it to stop.
  if (camera != nullptr && stream != nullptr && !control.lost.load()) {
    Error ignored;
    arv_camera_stop_acquisition(camera, ignored.out());
  }
  if (stream != nullptr) {
    guint64 completed = 0, failures = 0, underruns = 0;
    arv_stream_get_statistics(stream, &completed, &failures, &underruns);
    counters.stream_underruns += underruns;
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
}

void AravisCamera::Impl::count_incomplete(ArvBufferStatus status) {
  switch (status) {
    case ARV_BUFFER_STATUS_TIMEOUT: ++counters.buffer_timeout; break;
    case ARV_BUFFER_STATUS_MISSING_PACKETS: ++counters.buffer_missing_packets; break;
    case ARV_BUFFER_STATUS_WRONG_PACKET_ID: ++counters.buffer_wrong_packet_id; break;
    case ARV_BUFFER_STATUS_SIZE_MISMATCH: ++counters.buffer_size_mismatch; break;
    case ARV_BUFFER_STATUS_ABORTED: ++counters.buffer_aborted; break;
    default: ++counters.buffer_other; break;
  }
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

// Copies a complete buffer out; the caller pushes it back to Aravis right after.
IoStatus AravisCamera::Impl::deliver(ArvBuffer* buffer, Frame& out) {
  const ArvBufferPayloadType payload = arv_buffer_get_payload_type(buffer);
  const bool image = payload == ARV_BUFFER_PAYLOAD_TYPE_IMAGE ||
                     payload == ARV_BUFFER_PAYLOAD_TYPE_EXTENDED_CHUNK_DATA;
  const int w = image ? arv_buffer_get_image_width(buffer) : 0;
  const int h = image ? arv_buffer_get_image_height(buffer) : 0;
  gint x_padding = 0, y_padding = 0;
  if (image) arv_buffer_get_image_padding(buffer, &x_padding, &y_padding);
  size_t size = 0;
  const void* data = image ? arv_buffer_get_image_data(buffer, &size) : nullptr;
  const auto stride = static_cast<size_t>(w + x_padding);
  if (!image || arv_buffer_get_image_pixel_format(buffer) != ARV_PIXEL_FORMAT_MONO_8 ||
      w != info.width || h != info.height || data == nullptr ||
      size < stride * static_cast<size_t>(h - 1) + static_cast<size_t>(w)) {
    ++counters.wrong_format;
    return refuse(IoCode::protocol,
                  fmt::format("sent a frame that is not the {}x{} Mono8 image asked for",
                              info.width, info.height));
  }
  // A fresh Mat every time: the previous frame may still be in use downstream, and create() would
  // reuse its memory.
  const cv::Mat view(h, w, CV_8UC1, const_cast<void*>(data), stride);
  out.image = view.clone();
  out.sequence = block_ids.next(arv_buffer_get_frame_id(buffer));
  out.exposure = exposure_time(buffer);
  ++counters.frames_ok;
  return IoStatus::success();
}

AravisCamera::AravisCamera(AravisCameraConfig config, plc_io::Clock& clock)
    : impl_(std::make_unique<Impl>(std::move(config), clock)) {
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
  m.device_clock.reset();
  IoStatus s = m.create_camera();
  if (s.ok()) s = m.configure_and_start();
  if (!s.ok()) {
    m.release();
    return s;
  }
  m.watchdog.restart(m.clock.now());
  ++m.counters.opens;
  return s;
}

void AravisCamera::close() { impl_->release(); }

CameraInfo AravisCamera::info() const { return impl_->info; }

std::string AravisCamera::device_description() const { return impl_->description; }

AravisCounters AravisCamera::counters() const {
  AravisCounters c = impl_->counters;
  c.watchdog_trips = impl_->watchdog.trips();
  c.control_lost = impl_->control.signals.load();
  if (impl_->stream != nullptr) {
    guint64 completed = 0, failures = 0, underruns = 0;
    arv_stream_get_statistics(impl_->stream, &completed, &failures, &underruns);
    c.stream_underruns += underruns;
  }
  return c;
}

IoStatus AravisCamera::grab(Frame& out, TimeNs timeout) {
  Impl& m = *impl_;
  if (m.stream == nullptr) return m.refuse(IoCode::not_open, "not open");
  const auto lost = [&m] {
    return m.refuse(IoCode::unavailable, "lost control of the camera (heartbeat failed)");
  };
  const TimeNs deadline = m.clock.now() + std::max<TimeNs>(0, timeout);
  while (!m.control.lost.load()) {
    // Wake at the watchdog deadline too, so a silence is reported when it happens.
    const TimeNs wake = m.watchdog.tripped() ? deadline : std::min(deadline, m.watchdog.deadline());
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
    const ArvBufferStatus status = arv_buffer_get_status(buffer);
    if (status != ARV_BUFFER_STATUS_SUCCESS) {
      m.count_incomplete(status);
      arv_stream_push_buffer(m.stream, buffer);
      continue;
    }
    const IoStatus delivered = m.deliver(buffer, out);
    arv_stream_push_buffer(m.stream, buffer);
    if (delivered.ok()) m.watchdog.frame_arrived(m.clock.now());
    return delivered;
  }
  if (m.control.lost.load()) return lost();
  ++m.counters.grab_timeouts;
  const TimeNs now = m.clock.now();
  if (m.watchdog.check(now)) return IoStatus::fail(IoCode::timeout, silence_message(m.label(), m.watchdog.silent_for(now)));
  return m.refuse(IoCode::timeout,
                  fmt::format("no frame within {:.0f} ms", plc_io::ms_from_ns(timeout)));
}

}  // namespace cell::camera
