#pragma once
// Records every frame it is handed, losslessly, with its sidecar (sidecar.hpp), into one folder
// that FileCamera replays:
//
//   DIR/frames.mkv    FFV1 (lossless) in Matroska, 8-bit gray, through OpenCV's FFmpeg backend;
//   DIR/png/NNNNNN.png  instead, where this OpenCV build cannot write FFV1 (or format png asked);
//   DIR/frames.raw    format raw: uncompressed frames after a small header (file_camera.hpp), read
//                     back at memory speed, for replay benchmarks;
//   DIR/frames.jsonl  one line per recorded frame: index, sequence, exposure_ns, belt_travel_mm.
//
// Off the frame thread: submit() copies the image into a bounded queue and returns at once; a
// writer thread encodes and writes. When the queue is full the frame is dropped and counted, the
// caller is never held up; a dropped frame is simply absent from the recording (its sequence
// number shows the gap). Every format reads back bit for bit (the test checks every pixel).
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "cell/camera/camera.hpp"

namespace cell::camera {

enum class RecordingFormat { ffv1, png, raw };  // raw: file_camera.hpp kRecordingRaw

struct FrameRecorderConfig {
  std::string folder;                          // created if missing; must not hold a recording
  RecordingFormat format = RecordingFormat::ffv1;  // falls back to png when FFV1 cannot be written
  std::size_t queue_frames = 64;               // frames waiting for the writer before drops
  double nominal_rate_hz = 30.0;               // the video's rate tag; the sidecar has the times
  // Under virtual time nothing is real-time: submit() waits for room instead of dropping, so the
  // recording holds every frame. Never on a live line (the caller would wait for the disk).
  bool wait_when_full = false;
};

struct RecorderCounts {
  std::uint64_t frames_submitted = 0;
  std::uint64_t frames_written = 0;
  std::uint64_t frames_dropped = 0;  // queue full
  std::uint64_t write_errors = 0;    // frames the writer could not write (size change, disk)
};

class FrameRecorder {
 public:
  // Throws std::invalid_argument (naming the folder) when it cannot be made or already holds a
  // recording.
  explicit FrameRecorder(FrameRecorderConfig config);
  FrameRecorder(const FrameRecorder&) = delete;
  FrameRecorder& operator=(const FrameRecorder&) = delete;
  ~FrameRecorder();  // close()

  // Queues a copy of the frame; false when it was dropped (queue full, or closed). Thread-safe.
  bool submit(const Frame& frame, std::optional<double> belt_travel_mm);
  // Writes what is queued, then closes the video and the sidecar. Idempotent.
  void close();

  RecorderCounts counts() const;
  RecordingFormat format() const;  // the one in use after any fallback
  const std::string& folder() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cell::camera
