#include "cell/camera/frame_recorder.hpp"

#include <condition_variable>
#include <deque>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <stdexcept>
#include <thread>
#include <utility>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "camera_log.hpp"
#include "cell/camera/file_camera.hpp"
#include "cell/camera/sidecar.hpp"

namespace cell::camera {

namespace fs = std::filesystem;

namespace {

struct Queued {
  cv::Mat image;
  std::uint64_t sequence = 0;
  plc_io::TimeNs exposure = 0;
  std::optional<double> belt_travel_mm;
};

}  // namespace

struct FrameRecorder::Impl {
  explicit Impl(FrameRecorderConfig c) : config(std::move(c)), format(config.format) {}

  FrameRecorderConfig config;
  RecordingFormat format;
  cv::VideoWriter video;
  std::ofstream raw;  // format raw
  std::ofstream sidecar;
  std::thread writer;

  mutable std::mutex mutex;
  std::condition_variable wake;
  std::deque<Queued> queue;
  bool closing = false;
  std::size_t copying = 0;  // slots taken by submit() calls still copying their image
  RecorderCounts counts;
  cv::Size size;
  std::uint64_t next_index = 0;  // writer thread only

  void run();
  bool write(const Queued& q);
  bool open_video(cv::Size frame_size);
};

bool FrameRecorder::Impl::open_video(cv::Size frame_size) {
  const std::string path = (fs::path(config.folder) / kRecordingVideo).string();
  video.open(path, cv::CAP_FFMPEG, cv::VideoWriter::fourcc('F', 'F', 'V', '1'),
             config.nominal_rate_hz, frame_size, /*isColor=*/false);
  if (video.isOpened()) return true;
  camera_log().warn("recorder '{}': OpenCV cannot write FFV1 here; recording PNG images instead",
                    config.folder);
  fs::remove(path);
  std::lock_guard lock(mutex);
  format = RecordingFormat::png;
  return false;
}

// Writer thread: the image first, then its sidecar line, so the sidecar never names a frame the
// recording lacks.
bool FrameRecorder::Impl::write(const Queued& q) {
  if (next_index == 0) {
    size = q.image.size();
    if (format == RecordingFormat::png) fs::create_directories(fs::path(config.folder) / kRecordingImages);
    if (format == RecordingFormat::ffv1 && !open_video(size))
      fs::create_directories(fs::path(config.folder) / kRecordingImages);
    if (format == RecordingFormat::raw) {
      raw.open(fs::path(config.folder) / kRecordingRaw, std::ios::binary | std::ios::trunc);
      const auto w = static_cast<std::uint32_t>(size.width), h = static_cast<std::uint32_t>(size.height);
      const unsigned char header_size[8] = {static_cast<unsigned char>(w), static_cast<unsigned char>(w >> 8),
                                            static_cast<unsigned char>(w >> 16), static_cast<unsigned char>(w >> 24),
                                            static_cast<unsigned char>(h), static_cast<unsigned char>(h >> 8),
                                            static_cast<unsigned char>(h >> 16), static_cast<unsigned char>(h >> 24)};
      raw.write(kRawMagic, sizeof kRawMagic);
      raw.write(reinterpret_cast<const char*>(header_size), sizeof header_size);
    }
  }
  if (q.image.size() != size || q.image.type() != CV_8UC1) {
    camera_log().error("recorder '{}': frame {} is {}x{}, the recording {}x{}: not written",
                       config.folder, q.sequence, q.image.cols, q.image.rows, size.width,
                       size.height);
    return false;
  }
  if (format == RecordingFormat::ffv1) {
    video.write(q.image);
  } else if (format == RecordingFormat::raw) {
    raw.write(reinterpret_cast<const char*>(q.image.data), static_cast<std::streamsize>(q.image.total()));
    if (!raw) {
      camera_log().error("recorder '{}': cannot write {}", config.folder, kRecordingRaw);
      return false;
    }
  } else {
    const fs::path file =
        fs::path(config.folder) / kRecordingImages / fmt::format("{:06d}.png", next_index);
    if (!cv::imwrite(file.string(), q.image)) {
      camera_log().error("recorder '{}': cannot write {}", config.folder, file.string());
      return false;
    }
  }
  sidecar << format_sidecar_line({next_index, q.sequence, q.exposure, q.belt_travel_mm}) << '\n';
  ++next_index;
  return static_cast<bool>(sidecar);
}

void FrameRecorder::Impl::run() {
  std::unique_lock lock(mutex);
  for (;;) {
    wake.wait(lock, [this] { return (closing && copying == 0) || !queue.empty(); });
    if (queue.empty()) break;  // closing, and everything accepted is written
    Queued q = std::move(queue.front());
    queue.pop_front();
    wake.notify_all();  // a submit() waiting for room (wait_when_full)
    lock.unlock();
    const bool ok = write(q);
    lock.lock();
    ++(ok ? counts.frames_written : counts.write_errors);
  }
}

FrameRecorder::FrameRecorder(FrameRecorderConfig config)
    : impl_(std::make_unique<Impl>(std::move(config))) {
  Impl& m = *impl_;
  if (m.config.folder.empty()) throw std::invalid_argument("record: expected a folder");
  if (m.config.queue_frames == 0) throw std::invalid_argument("record: queue_frames must be > 0");
  std::error_code ec;
  fs::create_directories(m.config.folder, ec);
  if (ec || !fs::is_directory(m.config.folder))
    throw std::invalid_argument(
        fmt::format("record: cannot make the folder '{}': {}", m.config.folder, ec.message()));
  const fs::path sidecar = fs::path(m.config.folder) / kRecordingSidecar;
  if (fs::exists(sidecar))
    throw std::invalid_argument(
        fmt::format("record: '{}' already holds a recording ({})", m.config.folder, kRecordingSidecar));
  m.sidecar.open(sidecar);
  if (!m.sidecar)
    throw std::invalid_argument(fmt::format("record: cannot write '{}'", sidecar.string()));
  m.writer = std::thread([&m] { m.run(); });
}

FrameRecorder::~FrameRecorder() { close(); }

bool FrameRecorder::submit(const Frame& frame, std::optional<double> belt_travel_mm) {
  Impl& m = *impl_;
  std::unique_lock lock(m.mutex);
  ++m.counts.frames_submitted;
  if (m.config.wait_when_full)
    m.wake.wait(lock, [&m] { return m.closing || m.queue.size() + m.copying < m.config.queue_frames; });
  if (m.closing || m.queue.size() + m.copying >= m.config.queue_frames) {
    ++m.counts.frames_dropped;
    return false;
  }
  ++m.copying;
  lock.unlock();
  // The copy is made outside the lock: the caller's image may be reused as soon as we return.
  Queued q{frame.image.clone(), frame.sequence, frame.exposure, belt_travel_mm};
  lock.lock();
  --m.copying;
  m.queue.push_back(std::move(q));
  m.wake.notify_all();  // the writer (and no submitter: they wait for room, not for items)
  return true;
}

void FrameRecorder::close() {
  Impl& m = *impl_;
  {
    std::lock_guard lock(m.mutex);
    m.closing = true;
  }
  m.wake.notify_all();
  if (m.writer.joinable()) m.writer.join();
  if (m.video.isOpened()) m.video.release();
  if (m.raw.is_open()) m.raw.close();
  if (m.sidecar.is_open()) m.sidecar.close();
}

RecorderCounts FrameRecorder::counts() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->counts;
}

RecordingFormat FrameRecorder::format() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->format;
}

const std::string& FrameRecorder::folder() const { return impl_->config.folder; }

}  // namespace cell::camera
