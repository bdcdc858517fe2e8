#pragma once
// Frame watchdog shared by the camera backends: a camera that stops sending (a killed GigE camera,
// an unplugged USB cable) gives no error for seconds, so each backend notices silence itself.
// Pure: the time comes in as an argument.
#include <cstdint>
#include <string>

#include "plc_io/clock.hpp"

namespace cell::camera {

class FrameWatchdog {
 public:
  explicit FrameWatchdog(plc_io::TimeNs frame_timeout) : frame_timeout_(frame_timeout) {}

  // Acquisition (re)started at `now`: silence is counted from here.
  void restart(plc_io::TimeNs now) {
    last_frame_ = now;
    tripped_ = false;
  }
  void frame_arrived(plc_io::TimeNs now) { restart(now); }

  // The latest time a grab may wait before the watchdog has to speak.
  plc_io::TimeNs deadline() const { return last_frame_ + frame_timeout_; }
  plc_io::TimeNs silent_for(plc_io::TimeNs now) const { return now - last_frame_; }

  // True when the camera has been silent for frame_timeout or longer at `now`; the first such
  // call of a silence counts one trip.
  bool check(plc_io::TimeNs now) {
    if (silent_for(now) < frame_timeout_) return false;
    if (!tripped_) {
      tripped_ = true;
      ++trips_;
    }
    return true;
  }
  bool tripped() const { return tripped_; }
  std::uint64_t trips() const { return trips_; }
  plc_io::TimeNs frame_timeout() const { return frame_timeout_; }

 private:
  plc_io::TimeNs frame_timeout_;
  plc_io::TimeNs last_frame_ = 0;
  bool tripped_ = false;
  std::uint64_t trips_ = 0;
};

// "camera 'X' silent for N ms": the one sentence both backends use.
std::string silence_message(const std::string& camera_name, plc_io::TimeNs silent_ns);

}  // namespace cell::camera
