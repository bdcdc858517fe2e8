#include "cell/camera/video_capture_camera.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdlib>
#include <deque>
#include <filesystem>
#include <mutex>
#include <thread>
#include <utility>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "cell/camera/frame_watchdog.hpp"

namespace cell::camera {

using plc_io::IoCode;
using plc_io::IoStatus;
using plc_io::TimeNs;

namespace {

constexpr const char* kV4lSelectTimeoutVariable = "OPENCV_VIDEOIO_V4L_SELECT_TIMEOUT";
// Frames held between the reader thread and grab(): enough to ride out one late grab, few enough
// that a live image is never old.
constexpr std::size_t kQueueFrames = 2;
// A live device that fails to read (unplugged, stalled) is retried at this pace, not in a spin.
constexpr auto kReadRetryPause = std::chrono::milliseconds(20);

bool is_device_path(const std::string& source) { return source.rfind("/dev/", 0) == 0; }
bool is_image_pattern(const std::string& source) { return source.find('%') != std::string::npos; }

int api_for(const std::string& source) {
  if (is_device_path(source)) return cv::CAP_V4L2;
  if (is_image_pattern(source)) return cv::CAP_IMAGES;
  return cv::CAP_ANY;
}

// OpenCV reads the variable once per process; an operator's own setting wins.
void bound_v4l_select_timeout(TimeNs frame_timeout) {
  const auto seconds = std::max<long long>(1, static_cast<long long>(std::ceil(plc_io::s_from_ns(frame_timeout))));
  setenv(kV4lSelectTimeoutVariable, std::to_string(seconds).c_str(), /*overwrite=*/0);
}

struct Pending {
  cv::Mat image;
  TimeNs read_at = 0;
};

}  // namespace

cv::Mat to_mono8(const cv::Mat& image) {
  cv::Mat eight = image;
  if (image.depth() == CV_16U) image.convertTo(eight, CV_8U, 1.0 / 256.0);
  cv::Mat mono;
  switch (eight.channels()) {
    case 1: mono = eight; break;
    case 3: cv::cvtColor(eight, mono, cv::COLOR_BGR2GRAY); break;
    case 4: cv::cvtColor(eight, mono, cv::COLOR_BGRA2GRAY); break;
    default: return {};
  }
  return mono.depth() == CV_8U ? mono : cv::Mat{};
}

std::string check_config(const VideoCaptureConfig& c) {
  if (c.source.empty()) return "source: expected a V4L2 device path, a video file or an image pattern";
  if (c.width < 0 || c.height < 0) return "width/height: expected >= 0 pixels (0 = as delivered)";
  if (c.frame_rate_hz < 0.0 || !std::isfinite(c.frame_rate_hz))
    return "frame_rate_hz: expected >= 0 (0 = as fast as grabbed)";
  if (c.frame_timeout <= 0) return "frame_timeout: expected > 0 ms";
  return {};
}

struct VideoCaptureCamera::Impl {
  Impl(VideoCaptureConfig c, plc_io::Clock& k)
      : config(std::move(c)), clock(k), live(is_device_path(config.source)),
        watchdog(config.frame_timeout) {}

  VideoCaptureConfig config;
  plc_io::Clock& clock;
  const bool live;
  cv::VideoCapture capture;  // used by the reader thread only while it runs
  std::thread reader;

  mutable std::mutex mutex;
  std::condition_variable frame_ready;
  std::condition_variable space_free;
  std::deque<Pending> queue;
  bool stopping = false;
  bool ended = false;

  FrameWatchdog watchdog;
  VideoCaptureCounters counters;  // frames_dropped and read_failures under `mutex`
  CameraInfo info;
  std::uint64_t next_sequence = 0;
  TimeNs started_at = 0;

  IoStatus refuse(IoCode code, const std::string& why) const {
    return IoStatus::fail(code, fmt::format("video source '{}': {}", config.source, why));
  }
  IoStatus open_capture();
  IoStatus apply_device_settings();
  IoStatus wait_first_frame();
  void read_loop();
  bool push(cv::Mat image, TimeNs read_at);
  IoStatus deliver(Pending pending, Frame& out);
  void stop();
};

IoStatus VideoCaptureCamera::Impl::open_capture() {
  if (live) bound_v4l_select_timeout(config.frame_timeout);
  if (!live && !is_image_pattern(config.source) && !std::filesystem::exists(config.source))
    return refuse(IoCode::config, "no such file");
  if (!capture.open(config.source, api_for(config.source)) || !capture.isOpened())
    return refuse(live ? IoCode::unavailable : IoCode::config, "OpenCV cannot open it");
  return live ? apply_device_settings() : IoStatus::success();
}

IoStatus VideoCaptureCamera::Impl::apply_device_settings() {
  if (config.width > 0) capture.set(cv::CAP_PROP_FRAME_WIDTH, config.width);
  if (config.height > 0) capture.set(cv::CAP_PROP_FRAME_HEIGHT, config.height);
  if (config.frame_rate_hz > 0) capture.set(cv::CAP_PROP_FPS, config.frame_rate_hz);
  const auto w = static_cast<int>(capture.get(cv::CAP_PROP_FRAME_WIDTH));
  const auto h = static_cast<int>(capture.get(cv::CAP_PROP_FRAME_HEIGHT));
  if ((config.width > 0 && w != config.width) || (config.height > 0 && h != config.height))
    return refuse(IoCode::config,
                  fmt::format("asked for {}x{} but the device delivers {}x{}", config.width,
                              config.height, w, h));
  return IoStatus::success();
}

bool VideoCaptureCamera::Impl::push(cv::Mat image, TimeNs read_at) {
  std::unique_lock lock(mutex);
  if (live) {
    while (queue.size() >= kQueueFrames) {
      queue.pop_front();
      ++counters.frames_dropped;
    }
  } else {
    space_free.wait(lock, [this] { return stopping || queue.size() < kQueueFrames; });
  }
  if (stopping) return false;
  queue.push_back({std::move(image), read_at});
  frame_ready.notify_one();
  return true;
}

void VideoCaptureCamera::Impl::read_loop() {
  for (;;) {
    cv::Mat raw;
    const bool got = capture.read(raw) && !raw.empty();
    const TimeNs read_at = clock.now();
    {
      std::lock_guard lock(mutex);
      if (stopping) return;
      if (!got && !live) {
        ended = true;
        frame_ready.notify_all();
        return;
      }
      if (!got) ++counters.read_failures;
    }
    if (!got) {
      std::this_thread::sleep_for(kReadRetryPause);
      continue;
    }
    if (!push(to_mono8(raw), read_at)) return;
  }
}

IoStatus VideoCaptureCamera::Impl::wait_first_frame() {
  std::unique_lock lock(mutex);
  const auto wait = std::chrono::nanoseconds(config.frame_timeout);
  frame_ready.wait_for(lock, wait, [this] { return !queue.empty() || ended; });
  if (queue.empty() && ended) return refuse(IoCode::unavailable, "has no frames");
  if (queue.empty())
    return refuse(IoCode::timeout, fmt::format("no first frame within {:.0f} ms",
                                               plc_io::ms_from_ns(config.frame_timeout)));
  info.width = queue.front().image.cols;
  info.height = queue.front().image.rows;
  const double fps = capture.get(cv::CAP_PROP_FPS);
  info.frame_rate_hz = config.frame_rate_hz > 0 ? config.frame_rate_hz : (fps > 0 ? fps : 0.0);
  return IoStatus::success();
}

void VideoCaptureCamera::Impl::stop() {
  {
    std::lock_guard lock(mutex);
    stopping = true;
  }
  frame_ready.notify_all();
  space_free.notify_all();
  if (reader.joinable()) reader.join();  // a V4L2 read may take up to the select timeout
  capture.release();
  std::lock_guard lock(mutex);
  queue.clear();
  stopping = false;
  ended = false;
}

IoStatus VideoCaptureCamera::Impl::deliver(Pending pending, Frame& out) {
  const cv::Mat& image = pending.image;
  if (image.empty() ||
      (!live && ((config.width > 0 && image.cols != config.width) ||
                 (config.height > 0 && image.rows != config.height)))) {
    ++counters.wrong_size;
    ++next_sequence;
    return refuse(IoCode::protocol,
                  fmt::format("frame {} is {}x{} with {} channels, expected {}x{} gray",
                              next_sequence - 1, image.cols, image.rows, image.channels(),
                              config.width, config.height));
  }
  out.sequence = next_sequence++;
  if (!live && config.frame_rate_hz > 0) {
    out.exposure = started_at + static_cast<TimeNs>(static_cast<double>(out.sequence) * 1e9 /
                                                    config.frame_rate_hz);
    clock.sleep_until(out.exposure);
  } else {
    out.exposure = live ? pending.read_at : clock.now();
  }
  out.image = std::move(pending.image);
  watchdog.frame_arrived(clock.now());
  ++counters.frames_ok;
  return IoStatus::success();
}

VideoCaptureCamera::VideoCaptureCamera(VideoCaptureConfig config, plc_io::Clock& clock)
    : impl_(std::make_unique<Impl>(std::move(config), clock)) {
  impl_->info.width = impl_->config.width;
  impl_->info.height = impl_->config.height;
  impl_->info.frame_rate_hz = impl_->config.frame_rate_hz;
}

VideoCaptureCamera::~VideoCaptureCamera() { close(); }

std::string VideoCaptureCamera::name() const { return "video:" + impl_->config.source; }

IoStatus VideoCaptureCamera::open() {
  Impl& m = *impl_;
  m.stop();
  IoStatus s = m.open_capture();
  if (!s.ok()) {
    m.capture.release();
    return s;
  }
  m.next_sequence = 0;
  m.started_at = m.clock.now();
  m.watchdog.restart(m.started_at);
  m.reader = std::thread([&m] { m.read_loop(); });
  s = m.wait_first_frame();
  if (!s.ok()) m.stop();
  return s;
}

void VideoCaptureCamera::close() { impl_->stop(); }

CameraInfo VideoCaptureCamera::info() const { return impl_->info; }

bool VideoCaptureCamera::at_end() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->ended && impl_->queue.empty();
}

VideoCaptureCounters VideoCaptureCamera::counters() const {
  std::lock_guard lock(impl_->mutex);
  VideoCaptureCounters c = impl_->counters;
  c.watchdog_trips = impl_->watchdog.trips();
  return c;
}

IoStatus VideoCaptureCamera::grab(Frame& out, TimeNs timeout) {
  Impl& m = *impl_;
  if (!m.reader.joinable()) return m.refuse(IoCode::not_open, "not open");
  const TimeNs now = m.clock.now();
  // Wake at the watchdog deadline too, so a silence is reported when it happens.
  TimeNs wait = std::max<TimeNs>(0, timeout);
  if (!m.watchdog.tripped()) wait = std::min(wait, std::max<TimeNs>(0, m.watchdog.deadline() - now));
  std::unique_lock lock(m.mutex);
  m.frame_ready.wait_for(lock, std::chrono::nanoseconds(wait),
                         [&m] { return !m.queue.empty() || m.ended; });
  if (!m.queue.empty()) {
    Pending pending = std::move(m.queue.front());
    m.queue.pop_front();
    m.space_free.notify_one();
    lock.unlock();
    return m.deliver(std::move(pending), out);
  }
  if (m.ended)
    return m.refuse(IoCode::unavailable, fmt::format("end of stream after {} frames", m.next_sequence));
  lock.unlock();
  ++m.counters.grab_timeouts;
  const TimeNs later = m.clock.now();
  if (m.watchdog.check(later))
    return IoStatus::fail(IoCode::timeout, silence_message(m.config.source, m.watchdog.silent_for(later)));
  return m.refuse(IoCode::timeout, fmt::format("no frame within {:.0f} ms", plc_io::ms_from_ns(timeout)));
}

}  // namespace cell::camera
