#include "calibration/reject_timing.hpp"

#include <cmath>

namespace calibration {

RejectResult fit_reject_arm(const std::vector<TestFire>& fires, std::optional<double> arm_x_mm) {
  RejectResult out;
  std::vector<double> lat_ms, xs;
  int missed = 0;
  for (const auto& f : fires) {
    if (!f.confirm_s) {
      ++missed;
      continue;
    }
    const double l = (*f.confirm_s - f.fire_s) * 1000.0;
    if (l < 0.0) {
      out.error = "confirmations after their fires, got one " + std::to_string(-l) + " ms before";
      return out;
    }
    lat_ms.push_back(l);
    if (f.part_x_mm) xs.push_back(*f.part_x_mm);
  }
  if (lat_ms.size() < 3) {
    out.error = "at least 3 confirmed test fires, got " + std::to_string(lat_ms.size()) + " (" +
                std::to_string(missed) + " missed)";
    return out;
  }
  RejectArm& a = out.arm;
  double mean = 0;
  for (double l : lat_ms) mean += l;
  mean /= static_cast<double>(lat_ms.size());
  double var = 0;
  for (double l : lat_ms) var += (l - mean) * (l - mean);
  a.latency_ms = mean;
  a.jitter_ms = std::sqrt(var / static_cast<double>(lat_ms.size() - 1));
  a.fires = static_cast<int>(fires.size());
  a.missed = missed;
  if (!xs.empty()) {
    double sx = 0;
    for (double x : xs) sx += x;
    a.arm_x_mm = sx / static_cast<double>(xs.size());
  } else if (arm_x_mm) {
    a.arm_x_mm = *arm_x_mm;
  } else {
    out.error = "the arm's belt x: part positions with the fires, or --arm-x-mm";
    return out;
  }
  a.present = true;
  a.method = "test_fires";
  return out;
}

}  // namespace calibration
