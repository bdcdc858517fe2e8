#include "cell/camera/frame_stamps.hpp"

#include <algorithm>

namespace cell::camera {

std::uint64_t BlockIdUnwrapper::next(std::uint64_t raw) {
  late_ = false;
  if (started_) {
    const bool wrapped_since = last_raw_ < kWrapWindow && raw <= kMax16 && raw > kMax16 - kWrapWindow;
    const std::uint64_t behind = raw < last_raw_ ? last_raw_ - raw
                                 : wrapped_since ? last_raw_ + (kMax16 - raw)
                                                 : 0;
    if (behind > 0 && behind <= kLateWindow && behind < sequence_) {
      late_ = true;
      return sequence_ - behind;
    }
  }
  if (!started_) {
    sequence_ = raw;
  } else if (raw > last_raw_) {
    sequence_ += raw - last_raw_;
  } else if (last_raw_ <= kMax16 && last_raw_ > kMax16 - kWrapWindow && raw < kWrapWindow) {
    // Wrapped: last_raw_ .. 65535, then 1 .. raw (0 is never sent).
    sequence_ += (kMax16 - last_raw_) + raw;
  } else {
    // The camera restarted its count (or repeated an id): one step, the count stays increasing.
    sequence_ += 1;
  }
  started_ = true;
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
