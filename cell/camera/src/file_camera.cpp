#include "cell/camera/file_camera.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <utility>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "camera_log.hpp"
#include "cell/camera/pixel_format.hpp"

namespace cell::camera {

namespace fs = std::filesystem;
using plc_io::IoCode;
using plc_io::IoStatus;
using plc_io::TimeNs;

namespace {

bool is_image_file(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext == ".png" || ext == ".pgm" || ext == ".tif" || ext == ".tiff" || ext == ".bmp";
}

std::vector<std::string> images_in(const fs::path& folder) {
  std::vector<std::string> files;
  for (const fs::directory_entry& e : fs::directory_iterator(folder))
    if (e.is_regular_file() && is_image_file(e.path())) files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  return files;
}

[[noreturn]] void bad_path(const FileCameraConfig& c, const std::string& why) {
  throw std::invalid_argument(fmt::format("camera.file.path: '{}' {}", c.path, why));
}

Footage folder_footage(const FileCameraConfig& c) {
  Footage f;
  const fs::path dir(c.path);
  const bool recording = fs::exists(dir / kRecordingSidecar);
  if (recording) f.sidecar = (dir / kRecordingSidecar).string();
  if (recording && fs::exists(dir / kRecordingRaw)) {
    f.kind = Footage::Kind::raw;
    f.source = (dir / kRecordingRaw).string();
    return f;
  }
  if (recording && fs::exists(dir / kRecordingVideo)) {
    f.kind = Footage::Kind::video;
    f.source = (dir / kRecordingVideo).string();
    return f;
  }
  const fs::path images = recording ? dir / kRecordingImages : dir;
  f.kind = Footage::Kind::image_folder;
  f.source = images.string();
  if (fs::is_directory(images)) f.images = images_in(images);
  if (f.images.empty()) bad_path(c, "holds no footage (no frames.mkv, no images)");
  return f;
}

}  // namespace

std::string check_config(const FileCameraConfig& c) {
  if (c.path.empty()) return "path: expected a video file, an image pattern or a folder of images";
  if (c.frame_rate_hz < 0.0 || !std::isfinite(c.frame_rate_hz))
    return fmt::format("frame_rate_hz: expected >= 0 (0 = the file's own), got {}", c.frame_rate_hz);
  if (c.width < 0) return fmt::format("width: expected >= 0 pixels (0 = any), got {}", c.width);
  if (c.height < 0) return fmt::format("height: expected >= 0 pixels (0 = any), got {}", c.height);
  return {};
}

Footage resolve_footage(const FileCameraConfig& c) {
  Footage f;
  if (c.path.find('%') != std::string::npos) {
    f.kind = Footage::Kind::image_pattern;
    f.source = c.path;
  } else if (fs::is_directory(c.path)) {
    f = folder_footage(c);
  } else if (fs::is_regular_file(c.path)) {
    f.kind = Footage::Kind::video;
    f.source = c.path;
    const fs::path beside = fs::path(c.path).replace_extension(".jsonl");
    if (fs::exists(beside)) f.sidecar = beside.string();
  } else {
    bad_path(c, "does not exist");
  }
  if (!c.sidecar.empty()) {
    if (!fs::is_regular_file(c.sidecar))
      throw std::invalid_argument(
          fmt::format("camera.file.sidecar: '{}' does not exist", c.sidecar));
    f.sidecar = c.sidecar;
  }
  return f;
}

struct FileCamera::Impl {
  Impl(FileCameraConfig c, plc_io::Clock& k)
      : config(std::move(c)), footage(resolve_footage(config)), clock(k) {
    if (!footage.sidecar.empty()) records = read_sidecar(footage.sidecar);
  }

  FileCameraConfig config;
  Footage footage;
  plc_io::Clock& clock;
  std::vector<SidecarRecord> records;
  cv::VideoCapture capture;
  std::ifstream raw_in;  // kind raw
  bool is_open = false;
  bool ended = false;
  std::uint64_t next_index = 0;
  TimeNs started_at = 0;
  double period_s = 0.0;  // without a sidecar
  CameraInfo info;
  CameraStats stats;

  IoStatus refuse(IoCode code, const std::string& why) const {
    return IoStatus::fail(code, fmt::format("camera 'file:{}': {}", config.path, why));
  }
  bool decode(cv::Mat& image);
  IoStatus end_of_stream();
  IoStatus open_source();
  IoStatus choose_rate();
};

bool FileCamera::Impl::decode(cv::Mat& image) {
  if (footage.kind == Footage::Kind::raw) {
    image.create(info.height, info.width, CV_8UC1);
    raw_in.read(reinterpret_cast<char*>(image.data), static_cast<std::streamsize>(image.total()));
    return raw_in.gcount() == static_cast<std::streamsize>(image.total());
  }
  if (footage.kind == Footage::Kind::image_folder) {
    if (next_index >= footage.images.size()) return false;
    image = cv::imread(footage.images[next_index], cv::IMREAD_UNCHANGED);
    return true;  // an unreadable image is a corrupt frame, not the end
  }
  return capture.read(image) && !image.empty();
}

IoStatus FileCamera::Impl::end_of_stream() {
  if (!ended && !records.empty() && next_index < records.size())
    camera_log().warn("camera 'file:{}': the footage ended after {} frames, its sidecar has {}",
                      config.path, next_index, records.size());
  ended = true;
  return refuse(IoCode::end_of_stream, fmt::format("end of stream after {} frames", next_index));
}

// Opens the source and learns the frame size before the first grab.
IoStatus FileCamera::Impl::open_source() {
  if (footage.kind == Footage::Kind::raw) {
    raw_in.open(footage.source, std::ios::binary);
    char magic[sizeof kRawMagic] = {};
    std::uint8_t size[8] = {};
    raw_in.read(magic, sizeof magic);
    raw_in.read(reinterpret_cast<char*>(size), sizeof size);
    auto u32 = [&](int at) { return size[at] | size[at + 1] << 8 | size[at + 2] << 16 | size[at + 3] << 24; };
    if (!raw_in || !std::equal(magic, magic + sizeof magic, kRawMagic) || u32(0) <= 0 || u32(4) <= 0 ||
        u32(0) > 65535 || u32(4) > 65535)
      return refuse(IoCode::config, fmt::format("'{}' is not a raw recording (no CELLRAW1 header)", footage.source));
    info.width = u32(0);
    info.height = u32(4);
    return IoStatus::success();
  }
  if (footage.kind == Footage::Kind::image_folder) {
    const cv::Mat first = cv::imread(footage.images.front(), cv::IMREAD_UNCHANGED);
    if (first.empty())
      return refuse(IoCode::config, fmt::format("OpenCV cannot read '{}'", footage.images.front()));
    info.width = first.cols;
    info.height = first.rows;
    return IoStatus::success();
  }
  const int api = footage.kind == Footage::Kind::image_pattern ? cv::CAP_IMAGES : cv::CAP_FFMPEG;
  if (!capture.open(footage.source, api) || !capture.isOpened())
    return refuse(IoCode::config, fmt::format("OpenCV cannot open '{}'", footage.source));
  info.width = static_cast<int>(capture.get(cv::CAP_PROP_FRAME_WIDTH));
  info.height = static_cast<int>(capture.get(cv::CAP_PROP_FRAME_HEIGHT));
  return IoStatus::success();
}

// The sidecar's own mean rate, else the configured one, else the video's.
IoStatus FileCamera::Impl::choose_rate() {
  if (records.size() >= 2) {
    const double span_s = plc_io::s_from_ns(records.back().exposure_ns - records.front().exposure_ns);
    info.frame_rate_hz = static_cast<double>(records.size() - 1) / span_s;
    return IoStatus::success();
  }
  double rate = config.frame_rate_hz;
  // An image sequence has no rate of its own (OpenCV makes one up).
  if (rate <= 0 && footage.kind == Footage::Kind::video) rate = capture.get(cv::CAP_PROP_FPS);
  if (!records.empty() && rate <= 0) rate = 1.0;  // one recorded frame: its time is all we need
  if (!(rate > 0))
    return refuse(IoCode::config,
                  "has no frame rate: give camera.file.frame_rate_hz or a sidecar");
  info.frame_rate_hz = rate;
  period_s = 1.0 / rate;
  return IoStatus::success();
}

FileCamera::FileCamera(FileCameraConfig config, plc_io::Clock& clock) {
  if (const std::string problem = check_config(config); !problem.empty())
    throw std::invalid_argument("camera.file." + problem);
  impl_ = std::make_unique<Impl>(std::move(config), clock);
  impl_->info = {impl_->config.width, impl_->config.height, impl_->config.frame_rate_hz};
}

FileCamera::~FileCamera() { close(); }

std::string FileCamera::name() const { return "file:" + impl_->config.path; }

IoStatus FileCamera::open() {
  Impl& m = *impl_;
  close();
  IoStatus s = m.open_source();
  if (s.ok()) s = m.choose_rate();
  if (!s.ok()) {
    m.capture.release();
    return s;
  }
  m.next_index = 0;
  m.ended = false;
  m.started_at = m.clock.now();
  m.is_open = true;
  ++m.stats.opens;
  return s;
}

void FileCamera::close() {
  impl_->capture.release();
  if (impl_->raw_in.is_open()) impl_->raw_in.close();
  impl_->is_open = false;
}

CameraInfo FileCamera::info() const { return impl_->info; }

bool FileCamera::at_end() const { return impl_->ended; }

const std::vector<SidecarRecord>& FileCamera::sidecar() const { return impl_->records; }

CameraStats FileCamera::stats() const {
  CameraStats c = impl_->stats;
  c.connected = impl_->is_open;
  return c;
}

IoStatus FileCamera::grab(Frame& out, TimeNs /*timeout*/) {
  Impl& m = *impl_;
  if (!m.is_open) return m.refuse(IoCode::not_open, "not open");
  if (m.ended || (!m.records.empty() && m.next_index >= m.records.size())) return m.end_of_stream();
  cv::Mat raw;
  if (!m.decode(raw)) return m.end_of_stream();
  const std::uint64_t index = m.next_index++;
  TimeNs exposure = 0;
  if (m.records.empty()) {
    exposure = m.started_at + static_cast<TimeNs>(std::llround(static_cast<double>(index) * m.period_s * 1e9));
    out.sequence = index;
  } else {
    exposure = m.records[index].exposure_ns;
    out.sequence = m.records[index].sequence;
    if (index > 0) m.stats.frames_missed += out.sequence - m.records[index - 1].sequence - 1;
  }
  cv::Mat mono = raw.empty() ? cv::Mat{} : to_mono8(raw);
  const bool size_ok = !mono.empty() && (m.config.width == 0 || mono.cols == m.config.width) &&
                       (m.config.height == 0 || mono.rows == m.config.height);
  m.clock.sleep_until(exposure);
  if (!size_ok) {
    ++m.stats.frames_corrupt;
    return m.refuse(kCorruptFrame,
                    fmt::format("frame {} is {}x{} with {} channels, expected {}x{} gray: dropped",
                                index, raw.cols, raw.rows, raw.channels(), m.config.width,
                                m.config.height));
  }
  out.exposure = exposure;
  out.image = mono;
  ++m.stats.frames_delivered;
  return IoStatus::success();
}

}  // namespace cell::camera
