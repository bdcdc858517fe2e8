#pragma once
// Pure helpers that turn what a camera reports into a Frame's sequence and exposure time.
#include <array>
#include <cstddef>
#include <cstdint>

#include "plc_io/clock.hpp"

namespace cell::camera {

// GigE Vision 1.x block ids are 16 bits and skip 0 when they wrap (GigE Vision 2.0, chapter
// "GVSP": block_id 0 is reserved), so 65535 is followed by 1. Ids above 16 bits (GigE Vision 2.0
// extended ids, USB3 Vision) are taken as they are. The result only grows while ids do.
class BlockIdUnwrapper {
 public:
  static constexpr std::uint64_t kMax16 = 0xFFFF;

  std::uint64_t next(std::uint64_t raw);
  void reset() { started_ = false; }

 private:
  bool started_ = false;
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
