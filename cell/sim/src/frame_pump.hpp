#pragma once
// The simulated camera on the wall clock. A real camera exposes frame k at k / rate whatever its
// host does, and delivers it a readout later; the simulator's "sensor" is a renderer that may be
// slower than that for a frame with a new part in it (a can's sprite costs tens of ms). So on the
// wall clock frames are made ahead: one thread makes the sprites of the parts about to come into
// view, another composes frame k before its exposure time. The camera then hands frame k over at
// exposure + readout, stamped with its true exposure, as a real camera does. When the renderer
// cannot keep up it drops frames (a gap in the sequence numbers, as a camera whose buffers overran),
// never a frame stamped with a time it does not show.
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>
#include <thread>

#include <opencv2/core.hpp>

#include "cell/sim/line.hpp"
#include "plc_io/clock.hpp"

namespace cell::sim::detail {

struct PumpedFrame {
  std::uint64_t sequence = 0;
  plc_io::TimeNs exposure = 0;
  cv::Mat image;
};

class FramePump {
 public:
  // Frames 0, 1, ... at the line's frame rate, until its end time; at most `frames_ahead` made
  // before they are taken; a frame whose exposure is `max_late_ns` past when it could be started is
  // dropped.
  FramePump(Line& line, const plc_io::Clock& clock, int frames_ahead, plc_io::TimeNs max_late_ns);
  ~FramePump();
  // Starts making frames on the clock (the first grab: the run's clock has started by then).
  void start();
  FramePump(const FramePump&) = delete;
  FramePump& operator=(const FramePump&) = delete;

  // The next frame made, waiting for it at most until the clock reaches `deadline`; none when the
  // run is over or the deadline passed first.
  std::optional<PumpedFrame> next(plc_io::TimeNs deadline);
  std::uint64_t dropped() const;
  bool at_end() const;  // every frame of the run has been taken

 private:
  void make_frames();
  void make_sprites();
  plc_io::TimeNs exposure_of(std::uint64_t sequence) const;

  Line& line_;
  const plc_io::Clock& clock_;
  double frame_rate_hz_;
  std::size_t frames_ahead_;
  plc_io::TimeNs max_late_ns_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<PumpedFrame> ready_;
  bool finished_ = false;  // no frame will come after those in ready_
  bool stopping_ = false;
  std::uint64_t dropped_ = 0;
  std::thread sprites_;
  std::thread frames_;
};

}  // namespace cell::sim::detail
