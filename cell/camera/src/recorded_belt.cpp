#include "cell/camera/recorded_belt.hpp"

#include <algorithm>
#include <stdexcept>

namespace cell::camera {

RecordedBelt::RecordedBelt(std::vector<SidecarRecord> records) {
  for (const SidecarRecord& r : records) {
    if (!r.belt_travel_mm)
      throw std::invalid_argument("recorded belt: the sidecar has no belt_travel_mm");
    times_.push_back(r.exposure_ns);
    travel_mm_.push_back(*r.belt_travel_mm);
  }
  if (times_.empty()) throw std::invalid_argument("recorded belt: the sidecar has no frames");
}

plc_io::IoStatus RecordedBelt::read(plc_io::TimeNs now, plc_io::BeltSample& out) {
  out.time = now;
  const std::size_t n = times_.size();
  if (n == 1) {
    out.travel_mm = travel_mm_[0];
    out.speed_mm_s = 0.0;
    return plc_io::IoStatus::success();
  }
  // The segment [i, i + 1] that holds `now`, or the first / last one outside the recording.
  const auto it = std::upper_bound(times_.begin(), times_.end(), now);
  const std::size_t after = static_cast<std::size_t>(it - times_.begin());
  const std::size_t i = std::clamp<std::size_t>(after == 0 ? 0 : after - 1, 0, n - 2);
  const double dt_s = plc_io::s_from_ns(times_[i + 1] - times_[i]);
  out.speed_mm_s = (travel_mm_[i + 1] - travel_mm_[i]) / dt_s;
  if (after > 0 && times_[after - 1] == now) {
    out.travel_mm = travel_mm_[after - 1];  // a recorded instant: the recorded value, bit for bit
  } else {
    out.travel_mm = travel_mm_[i] + out.speed_mm_s * plc_io::s_from_ns(now - times_[i]);
  }
  return plc_io::IoStatus::success();
}

}  // namespace cell::camera
