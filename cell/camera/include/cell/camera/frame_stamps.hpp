#pragma once
// Pure helpers that turn what a camera reports into a Frame's sequence and exposure time.
#include <array>
#include <cstddef>
#include <cstdint>

#include "plc_io/clock.hpp"

namespace cell::camera {

// GigE Vision 1.x block ids are 16 bits and skip 0 when they wrap (GigE Vision 2.0, chapter
// "GVSP": block_id 0 is reserved), so 65535 is followed by 1. Ids above 16 bits (GigE Vision 2.0
// extended ids, USB3 Vision) are taken as they are. A frame at most kLateWindow ids behind the
// newest one (across a wrap too) came late: Aravis closes an incomplete frame when it gives up on
// it, which can be after a newer frame completed. It gets its own, smaller number and changes
// nothing else. A longer step back that is not a wrap (the camera restarted its count) counts as
// one frame, so the count keeps increasing.
class BlockIdUnwrapper {
 public:
  static constexpr std::uint64_t kMax16 = 0xFFFF;
  // A wrap is a step from the top kWrapWindow ids to the bottom kWrapWindow ids.
  static constexpr std::uint64_t kWrapWindow = 0x1000;
  // More frames than any stream keeps in flight (one buffer each).
  static constexpr std::uint64_t kLateWindow = 64;

  std::uint64_t next(std::uint64_t raw);
  // Whether the id last given to next() was a late frame's.
  bool last_was_late() const { return late_; }
  void reset() { started_ = false; }

 private:
  bool started_ = false;
  bool late_ = false;
  std::uint64_t last_raw_ = 0;
  std::uint64_t sequence_ = 0;
};

// Maps a camera's own timestamps onto the host clock. The host receive time is the device time
// plus an unknown offset plus a positive, varying delay, so device time + the smallest
// (host - device) difference over the recent frames is the receive time with the least delay:
// the jitter goes, the smallest delay stays in. A sliding window follows the slow drift of the two
// oscillators.
class DeviceClockMapper {
 public:
  static constexpr std::size_t kWindow = 64;

  // Feeds one frame's pair of times and returns the device time mapped to the host clock.
  std::int64_t map(std::int64_t device_ns, std::int64_t host_receive_ns);
  void reset() { count_ = 0; }

 private:
  std::array<std::int64_t, kWindow> offsets_{};
  std::size_t count_ = 0;
};

}  // namespace cell::camera
