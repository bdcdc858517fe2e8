#pragma once
// Footage as a camera: a video file (e.g. FFV1 in MKV/AVI, through OpenCV's FFmpeg backend), an
// image pattern ("frames/img_%04d.png"), a folder of images (its *.png, *.pgm, *.tif, *.bmp in
// name order), or a recording made by FrameRecorder (a folder holding frames.jsonl with
// frames.mkv or png/). Frames are converted to mono8.
//
// Time: with a sidecar (sidecar.hpp), frame n carries the sidecar's exposure_ns and sequence, as
// they were recorded, so a replay sees the recorded run's clock; otherwise frame n is exposed at
// open time + n / frame_rate_hz (the configured rate, else the file's own). grab() sleeps on the
// cell's clock until the frame's exposure: a VirtualClock replays as fast as the CPU allows, a
// SteadyClock in real time. Frames are decoded in grab(), on the caller's thread: footage does
// not stall, so the timeout is not needed. After the last frame grab() returns
// IoCode::end_of_stream and at_end() is true.
//
// The belt: a sidecar with belt travel answers it through RecordedBelt (recorded_belt.hpp);
// otherwise the line's configured speed or encoder does.
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cell/camera/camera.hpp"
#include "cell/camera/sidecar.hpp"
#include "plc_io/clock.hpp"

namespace cell::camera {

// The names FrameRecorder writes in its folder.
inline constexpr const char* kRecordingSidecar = "frames.jsonl";
inline constexpr const char* kRecordingVideo = "frames.mkv";
inline constexpr const char* kRecordingImages = "png";
// Uncompressed 8-bit frames back to back after a 16-byte header: "CELLRAW1", then width and height
// as little-endian u32. Lossless like FFV1 and PNG, and read at memory speed: footage for replay
// benchmarks and long regression runs, at the cost of disk (a 640x480 frame is 300 KiB).
inline constexpr const char* kRecordingRaw = "frames.raw";
inline constexpr char kRawMagic[8] = {'C', 'E', 'L', 'L', 'R', 'A', 'W', '1'};

struct FileCameraConfig {
  std::string path;
  // JSON lines; empty: the recording's frames.jsonl, or for a video "X.mkv" a "X.jsonl" beside it,
  // when it exists.
  std::string sidecar;
  double frame_rate_hz = 0;  // without a sidecar; 0 = the video's own rate
  int width = 0;             // required size; 0 = whatever comes (the first frame's)
  int height = 0;
};

// Empty when valid, else one sentence naming the key.
std::string check_config(const FileCameraConfig& config);

// What a path names, resolved once: the frames' source and the sidecar that goes with it.
struct Footage {
  enum class Kind { video, image_pattern, image_folder, raw } kind = Kind::video;
  std::string source;                 // the video, the pattern or the folder of images
  std::vector<std::string> images;    // image_folder: the files, in order
  std::string sidecar;                // empty when there is none
};
// Throws std::invalid_argument naming the key and the path when it holds no footage.
Footage resolve_footage(const FileCameraConfig& config);

class FileCamera final : public Camera {
 public:
  // Resolves the footage and reads the sidecar: a missing file or a bad sidecar throws
  // std::invalid_argument (a start-up configuration error).
  FileCamera(FileCameraConfig config, plc_io::Clock& clock);
  ~FileCamera() override;

  std::string name() const override;
  plc_io::IoStatus open() override;
  void close() override;
  CameraInfo info() const override;
  plc_io::IoStatus grab(Frame& out, plc_io::TimeNs timeout) override;
  bool at_end() const override;
  CameraStats stats() const override;

  // The sidecar's records (empty without one); RecordedBelt is built from them.
  const std::vector<SidecarRecord>& sidecar() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cell::camera
