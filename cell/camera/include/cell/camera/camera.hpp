#pragma once
// A grayscale industrial camera: Aravis (GigE Vision / USB3 Vision), V4L2, recorded footage, or
// the simulated line's camera. Lifecycle as every device: configured -> open() -> grab()... ->
// close().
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

// What grab() returns for a frame that arrived but must not be used: incomplete (missing
// packets, a buffer timeout), or not the image asked for (size, pixel format). The frame was
// dropped and counted in CameraStats::frames_corrupt; the camera is still there and the next
// grab() may succeed. (plc_io's IoCode has no camera-specific code; `protocol` is used for nothing
// else by a camera, so the loop can tell this case from a silence (timeout) or a lost camera
// (unavailable).)
inline constexpr plc_io::IoCode kCorruptFrame = plc_io::IoCode::protocol;
inline bool is_corrupt_frame(const plc_io::IoStatus& s) { return s.code == kCorruptFrame; }

// Counts since the camera object was made (across close/open). Fields a backend has no source for
// stay 0; the transport fields are the GigE Vision stream's.
struct CameraStats {
  std::uint64_t frames_delivered = 0;  // complete frames grab() returned
  std::uint64_t frames_corrupt = 0;    // incomplete/corrupt frames dropped (grab(): kCorruptFrame)
  std::uint64_t frames_missed = 0;     // sequence gaps: frames the camera made that never arrived
  std::uint64_t grab_timeouts = 0;     // grab() calls that returned timeout
  std::uint64_t watchdog_trips = 0;    // silences of frame_timeout or longer
  std::uint64_t opens = 0;             // successful open() calls
  std::uint64_t reconnects = 0;        // successful reopen after a fault (ReconnectingCamera)
  std::uint64_t reconnect_attempts = 0;
  bool connected = false;  // open and not known to be lost

  // GigE Vision stream (Aravis): buffers completed / failed, frames lost for want of a free buffer.
  std::uint64_t stream_completed = 0;
  std::uint64_t stream_failed = 0;
  std::uint64_t stream_underruns = 0;
  std::uint64_t packets_received = 0;
  std::uint64_t packets_missing = 0;
  std::uint64_t packets_resent = 0;
  std::uint64_t resend_requests = 0;
  // The stream socket's receive buffer: what was asked (0 = Aravis's automatic size) and what the
  // kernel granted (SO_RCVBUF as the kernel reports it, capped by net.core.rmem_max; -1 unknown).
  std::int64_t socket_buffer_requested_bytes = 0;
  std::int64_t socket_buffer_granted_bytes = -1;
  std::uint32_t packet_size_bytes = 0;  // GVSP packet size in use
};

class Camera : public plc_io::Device {
 public:
  virtual CameraInfo info() const = 0;
  // Waits up to `timeout` for the next complete frame. Only complete, successful buffers are
  // returned: a decision is never made on a partial image (see kCorruptFrame). A finite source
  // (footage, the simulator's run) returns IoCode::end_of_stream after its last frame.
  virtual plc_io::IoStatus grab(Frame& out, plc_io::TimeNs timeout) = 0;
  // True once a finite source has delivered its last frame. A live camera never ends.
  virtual bool at_end() const { return false; }
  virtual CameraStats stats() const { return {}; }
  // Exposes one frame now, for a camera configured with trigger = software; the frame then comes
  // through grab(). Cameras without a software trigger refuse (IoCode::config).
  virtual plc_io::IoStatus software_trigger() {
    return plc_io::IoStatus::fail(plc_io::IoCode::config,
                                  "camera '" + name() + "' has no software trigger");
  }
};

}  // namespace cell::camera
