#pragma once
// A camera through OpenCV's VideoCapture: a V4L2 device ("/dev/video0"), a video file
// ("belt.avi") or an image sequence ("frames/img_%04d.png"). Frames are converted to mono8.
//
// A reader thread owns the VideoCapture, so grab() can honour its timeout even though
// VideoCapture::read() blocks. For a live device the reader keeps only the newest frames (older
// ones are dropped and counted, so grab() never returns a stale image); for a file it reads one
// frame ahead and waits, so no frame is lost; at the end of a file grab() returns
// IoCode::unavailable "end of stream" and at_end() is true.
//
// V4L2: OpenCV waits for a stalled device for OPENCV_VIDEOIO_V4L_SELECT_TIMEOUT seconds (default
// 10), and reads that variable once per process, at the first frame any V4L2 capture reads. open()
// of a device therefore sets it (unless already set in the environment) to frame_timeout rounded up
// to whole seconds, so that close() does not hang for 10 s behind a stalled read; a process with
// several V4L2 cameras gets the value of the first one opened.
//
// Exposure time: a file source played at frame_rate_hz > 0 stamps frame n at open time + n /
// frame_rate_hz and grab() sleeps on the cell's clock until then (a VirtualClock makes replay as
// fast as the CPU allows); otherwise a frame is stamped with the clock's time when it was read
// (device) or grabbed (file at full speed).
#include <cstdint>
#include <memory>
#include <string>

#include "cell/camera/camera.hpp"
#include "plc_io/clock.hpp"

namespace cell::camera {

struct VideoCaptureConfig {
  std::string source;        // V4L2 device path, video file, or printf-style image pattern
  int width = 0;             // device: requested size; file: required size; 0 = whatever comes
  int height = 0;
  double frame_rate_hz = 0;  // device: requested rate; file: playback rate, 0 = as fast as grabbed
  plc_io::TimeNs frame_timeout = plc_io::ns_from_ms(1000);  // watchdog: silence before a fault
};

// Empty when valid, else one sentence naming the key.
std::string check_config(const VideoCaptureConfig& config);

struct VideoCaptureCounters {
  std::uint64_t frames_ok = 0;
  std::uint64_t frames_dropped = 0;  // live device: read but overtaken by a newer frame
  std::uint64_t read_failures = 0;   // live device: VideoCapture::read() returned nothing
  std::uint64_t wrong_size = 0;      // file frames that were not width x height
  std::uint64_t grab_timeouts = 0;
  std::uint64_t watchdog_trips = 0;
};

class VideoCaptureCamera final : public Camera {
 public:
  VideoCaptureCamera(VideoCaptureConfig config, plc_io::Clock& clock);
  ~VideoCaptureCamera() override;

  std::string name() const override;
  plc_io::IoStatus open() override;
  void close() override;
  CameraInfo info() const override;
  plc_io::IoStatus grab(Frame& out, plc_io::TimeNs timeout) override;
  bool at_end() const override;

  VideoCaptureCounters counters() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Converts any 8- or 16-bit, 1/3/4-channel image to CV_8UC1 (16 bit: the high byte).
cv::Mat to_mono8(const cv::Mat& image);

}  // namespace cell::camera
