#pragma once
// A grayscale industrial camera: Aravis (GigE Vision / USB3 Vision), OpenCV VideoCapture, or the
// simulated line's camera. Lifecycle as every device: configured -> open() -> grab()... -> close().
#include <cstdint>

#include <opencv2/core.hpp>

#include "plc_io/clock.hpp"
#include "plc_io/device.hpp"

namespace cell::camera {

struct Frame {
  cv::Mat image;               // CV_8UC1 (mono8)
  plc_io::TimeNs exposure = 0;  // mid-exposure time on the cell's clock
  std::uint64_t sequence = 0;  // frame counter from the camera; gaps mean dropped frames
};

struct CameraInfo {
  int width = 0;
  int height = 0;
  double frame_rate_hz = 0.0;
};

class Camera : public plc_io::Device {
 public:
  virtual CameraInfo info() const = 0;
  // Waits up to `timeout` for the next complete frame. Only complete, successful buffers are
  // returned: a decision is never made on a partial image.
  virtual plc_io::IoStatus grab(Frame& out, plc_io::TimeNs timeout) = 0;
  // True once a finite source (a video file, an image sequence) has delivered its last frame;
  // grab() then returns `unavailable`. A live camera never ends.
  virtual bool at_end() const { return false; }
};

}  // namespace cell::camera
