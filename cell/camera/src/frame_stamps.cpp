#include "cell/camera/frame_stamps.hpp"

#include <algorithm>

namespace cell::camera {

std::uint64_t BlockIdUnwrapper::next(std::uint64_t raw) {
  if (!started_) {
    started_ = true;
    sequence_ = raw;
  } else if (raw > kMax16 || last_raw_ > kMax16 || raw >= last_raw_) {
    sequence_ += raw >= last_raw_ ? raw - last_raw_ : 0;
  } else {
    // Wrapped: last_raw_ .. 65535, then 1 .. raw (0 is never sent).
    sequence_ += (kMax16 - last_raw_) + raw;
  }
  last_raw_ = raw;
  return sequence_;
}

std::int64_t DeviceClockMapper::map(std::int64_t device_ns, std::int64_t host_receive_ns) {
  offsets_[count_ % kWindow] = host_receive_ns - device_ns;
  ++count_;
  const auto filled = static_cast<std::ptrdiff_t>(std::min(count_, kWindow));
  const std::int64_t offset = *std::min_element(offsets_.begin(), offsets_.begin() + filled);
  return device_ns + offset;
}

}  // namespace cell::camera
