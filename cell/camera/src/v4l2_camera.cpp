#include "cell/camera/v4l2_camera.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdlib>
#include <deque>
#include <mutex>
#include <stdexcept>
#include <thread>
#include <utility>

#include <fmt/format.h>
#include <opencv2/videoio.hpp>

#include "cell/camera/frame_watchdog.hpp"
#include "cell/camera/pixel_format.hpp"

namespace cell::camera {

using plc_io::IoCode;
using plc_io::IoStatus;
using plc_io::TimeNs;

namespace {

constexpr const char* kV4lSelectTimeoutVariable = "OPENCV_VIDEOIO_V4L_SELECT_TIMEOUT";
// Frames held between the reader thread and grab(): enough to ride out one late grab, few enough
// that a live image is never old.
constexpr std::size_t kQueueFrames = 2;
// A device that fails to read (unplugged, stalled) is retried at this pace, not in a spin.
constexpr auto kReadRetryPause = std::chrono::milliseconds(20);

// OpenCV reads the variable once per process; an operator's own setting wins.
void bound_v4l_select_timeout(TimeNs frame_timeout) {
  const auto seconds =
      std::max<long long>(1, static_cast<long long>(std::ceil(plc_io::s_from_ns(frame_timeout))));
  setenv(kV4lSelectTimeoutVariable, std::to_string(seconds).c_str(), /*overwrite=*/0);
}

struct Pending {
  cv::Mat image;
  TimeNs read_at = 0;
};

}  // namespace

std::string v4l2_device_path(const std::string& device) {
  if (device.rfind("/dev/", 0) == 0 && device.size() > 5) return device;
  if (!device.empty() && device.size() <= 3 &&
      std::all_of(device.begin(), device.end(), [](char c) { return c >= '0' && c <= '9'; }))
    return "/dev/video" + device;
  return {};
}

std::string check_config(const V4l2CameraConfig& c) {
  if (v4l2_device_path(c.device).empty())
    return fmt::format("device: expected a /dev/... path or an index (0 = /dev/video0), got '{}'",
                       c.device);
  if (c.width < 0) return fmt::format("width: expected >= 0 pixels (0 = as delivered), got {}", c.width);
  if (c.height < 0)
    return fmt::format("height: expected >= 0 pixels (0 = as delivered), got {}", c.height);
  if (c.frame_rate_hz < 0.0 || !std::isfinite(c.frame_rate_hz))
    return fmt::format("frame_rate_hz: expected >= 0 (0 = the device's), got {}", c.frame_rate_hz);
  if (c.frame_timeout <= 0) return "frame_timeout: expected > 0 ms";
  return {};
}

struct V4l2Camera::Impl {
  Impl(V4l2CameraConfig c, plc_io::Clock& k)
      : config(std::move(c)), path(v4l2_device_path(config.device)), clock(k),
        watchdog(config.frame_timeout) {}

  V4l2CameraConfig config;
  std::string path;
  plc_io::Clock& clock;
  cv::VideoCapture capture;  // used by the reader thread only while it runs
  std::thread reader;

  mutable std::mutex mutex;
  std::condition_variable frame_ready;
  std::deque<Pending> queue;
  bool stopping = false;

  FrameWatchdog watchdog;
  CameraStats stats;                // frames_missed under `mutex`
  std::uint64_t read_failures = 0;  // under `mutex`
  CameraInfo info;
  std::uint64_t next_sequence = 0;

  IoStatus refuse(IoCode code, const std::string& why) const {
    return IoStatus::fail(code, fmt::format("camera '{}': {}", path, why));
  }
  IoStatus open_capture();
  IoStatus wait_first_frame();
  void read_loop();
  void push(cv::Mat image, TimeNs read_at);
  IoStatus deliver(Pending pending, Frame& out);
  void stop();
};

IoStatus V4l2Camera::Impl::open_capture() {
  bound_v4l_select_timeout(config.frame_timeout);
  if (!capture.open(path, cv::CAP_V4L2) || !capture.isOpened())
    return refuse(IoCode::unavailable, "OpenCV (V4L2) cannot open it");
  if (config.width > 0) capture.set(cv::CAP_PROP_FRAME_WIDTH, config.width);
  if (config.height > 0) capture.set(cv::CAP_PROP_FRAME_HEIGHT, config.height);
  if (config.frame_rate_hz > 0) capture.set(cv::CAP_PROP_FPS, config.frame_rate_hz);
  const auto w = static_cast<int>(capture.get(cv::CAP_PROP_FRAME_WIDTH));
  const auto h = static_cast<int>(capture.get(cv::CAP_PROP_FRAME_HEIGHT));
  if ((config.width > 0 && w != config.width) || (config.height > 0 && h != config.height))
    return refuse(IoCode::config, fmt::format("asked for {}x{} but the device delivers {}x{}",
                                              config.width, config.height, w, h));
  return IoStatus::success();
}

void V4l2Camera::Impl::push(cv::Mat image, TimeNs read_at) {
  std::lock_guard lock(mutex);
  while (queue.size() >= kQueueFrames) {
    queue.pop_front();
    ++stats.frames_missed;
  }
  queue.push_back({std::move(image), read_at});
  frame_ready.notify_one();
}

void V4l2Camera::Impl::read_loop() {
  for (;;) {
    cv::Mat raw;
    const bool got = capture.read(raw) && !raw.empty();
    const TimeNs read_at = clock.now();
    {
      std::lock_guard lock(mutex);
      if (stopping) return;
      if (!got) ++read_failures;
    }
    if (!got) {
      std::this_thread::sleep_for(kReadRetryPause);
      continue;
    }
    push(to_mono8(raw), read_at);
  }
}

IoStatus V4l2Camera::Impl::wait_first_frame() {
  std::unique_lock lock(mutex);
  const auto wait = std::chrono::nanoseconds(config.frame_timeout);
  if (!frame_ready.wait_for(lock, wait, [this] { return !queue.empty(); }))
    return refuse(IoCode::timeout, fmt::format("no first frame within {:.0f} ms",
                                               plc_io::ms_from_ns(config.frame_timeout)));
  info.width = queue.front().image.cols;
  info.height = queue.front().image.rows;
  const double fps = capture.get(cv::CAP_PROP_FPS);
  info.frame_rate_hz = config.frame_rate_hz > 0 ? config.frame_rate_hz : (fps > 0 ? fps : 0.0);
  return IoStatus::success();
}

void V4l2Camera::Impl::stop() {
  {
    std::lock_guard lock(mutex);
    stopping = true;
  }
  frame_ready.notify_all();
  if (reader.joinable()) reader.join();  // a V4L2 read may take up to the select timeout
  capture.release();
  std::lock_guard lock(mutex);
  queue.clear();
  stopping = false;
}

IoStatus V4l2Camera::Impl::deliver(Pending pending, Frame& out) {
  if (pending.image.empty()) {
    ++stats.frames_corrupt;
    return refuse(kCorruptFrame, "sent a frame that is not 8 or 16 bit with 1, 3 or 4 channels: dropped");
  }
  out.sequence = next_sequence++;
  out.exposure = pending.read_at;
  out.image = std::move(pending.image);
  watchdog.frame_arrived(clock.now());
  ++stats.frames_delivered;
  return IoStatus::success();
}

V4l2Camera::V4l2Camera(V4l2CameraConfig config, plc_io::Clock& clock) {
  if (const std::string problem = check_config(config); !problem.empty())
    throw std::invalid_argument("camera.v4l2." + problem);
  impl_ = std::make_unique<Impl>(std::move(config), clock);
  impl_->info = {impl_->config.width, impl_->config.height, impl_->config.frame_rate_hz};
}

V4l2Camera::~V4l2Camera() { close(); }

std::string V4l2Camera::name() const { return "v4l2:" + impl_->path; }

IoStatus V4l2Camera::open() {
  Impl& m = *impl_;
  m.stop();
  IoStatus s = m.open_capture();
  if (!s.ok()) {
    m.capture.release();
    return s;
  }
  m.next_sequence = 0;
  m.watchdog.restart(m.clock.now());
  m.reader = std::thread([&m] { m.read_loop(); });
  s = m.wait_first_frame();
  if (!s.ok()) {
    m.stop();
    return s;
  }
  ++m.stats.opens;
  return s;
}

void V4l2Camera::close() { impl_->stop(); }

CameraInfo V4l2Camera::info() const { return impl_->info; }

CameraStats V4l2Camera::stats() const {
  std::lock_guard lock(impl_->mutex);
  CameraStats c = impl_->stats;
  c.watchdog_trips = impl_->watchdog.trips();
  c.connected = impl_->reader.joinable();
  return c;
}

IoStatus V4l2Camera::grab(Frame& out, TimeNs timeout) {
  Impl& m = *impl_;
  if (!m.reader.joinable()) return m.refuse(IoCode::not_open, "not open");
  const TimeNs now = m.clock.now();
  // Wake at the watchdog deadline too, so a silence is reported when it happens.
  TimeNs wait = std::max<TimeNs>(0, timeout);
  if (!m.watchdog.tripped())
    wait = std::min(wait, std::max<TimeNs>(0, m.watchdog.deadline() - now));
  std::unique_lock lock(m.mutex);
  m.frame_ready.wait_for(lock, std::chrono::nanoseconds(wait), [&m] { return !m.queue.empty(); });
  if (!m.queue.empty()) {
    Pending pending = std::move(m.queue.front());
    m.queue.pop_front();
    lock.unlock();
    return m.deliver(std::move(pending), out);
  }
  ++m.stats.grab_timeouts;
  lock.unlock();
  const TimeNs later = m.clock.now();
  if (m.watchdog.check(later))
    return IoStatus::fail(IoCode::timeout, silence_message(m.path, m.watchdog.silent_for(later)));
  return m.refuse(IoCode::timeout,
                  fmt::format("no frame within {:.0f} ms", plc_io::ms_from_ns(timeout)));
}

}  // namespace cell::camera
