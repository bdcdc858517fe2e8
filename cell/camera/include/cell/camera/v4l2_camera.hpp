#pragma once
// A V4L2 camera (a USB webcam, a frame grabber) through OpenCV's VideoCapture with the V4L2
// backend. Frames are converted to mono8.
//
// A reader thread owns the VideoCapture, so grab() can honour its timeout even though
// VideoCapture::read() blocks. The reader keeps only the newest frames: older ones are dropped and
// counted (stats().frames_missed), so grab() never returns a stale image. A frame is stamped with
// the clock's time when it was read.
//
// OpenCV waits for a stalled device for OPENCV_VIDEOIO_V4L_SELECT_TIMEOUT seconds (default 10),
// and reads that variable once per process, at the first frame any V4L2 capture reads. open()
// therefore sets it (unless already set in the environment) to frame_timeout rounded up to whole
// seconds, so that close() does not hang for 10 s behind a stalled read; a process with several
// V4L2 cameras gets the value of the first one opened. The watchdog (frame_timeout) speaks first.
#include <cstdint>
#include <memory>
#include <string>

#include "cell/camera/camera.hpp"
#include "plc_io/clock.hpp"

namespace cell::camera {

struct V4l2CameraConfig {
  std::string device;  // "/dev/video0", or an index: "0" means /dev/video0
  int width = 0;       // requested size; 0 = the device's current one
  int height = 0;
  double frame_rate_hz = 0;                                 // requested rate; 0 = the device's
  plc_io::TimeNs frame_timeout = plc_io::ns_from_ms(1000);  // watchdog: silence before a fault
};

// Empty when valid, else one sentence naming the key.
std::string check_config(const V4l2CameraConfig& config);
// "/dev/videoN" for an index, the path as given otherwise; empty when it is neither.
std::string v4l2_device_path(const std::string& device);

class V4l2Camera final : public Camera {
 public:
  V4l2Camera(V4l2CameraConfig config, plc_io::Clock& clock);
  ~V4l2Camera() override;

  std::string name() const override;
  plc_io::IoStatus open() override;
  void close() override;
  CameraInfo info() const override;
  plc_io::IoStatus grab(Frame& out, plc_io::TimeNs timeout) override;
  CameraStats stats() const override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cell::camera
