#pragma once
// The reject arm's latency and position from test fires observed by the confirmation sensor.
#include <optional>
#include <string>
#include <vector>

#include "calibration/calibration.hpp"

namespace calibration {

struct TestFire {
  double fire_s = 0.0;                  // when the output was commanded
  std::optional<double> confirm_s;      // when the confirmation sensor saw the arm act
  std::optional<double> part_x_mm;      // belt x of the part at confirmation (from tracking)
};

struct RejectResult {
  RejectArm arm;  // present = false on failure
  std::string error;
};

// latency = mean(confirm - fire) over confirmed fires; jitter = their standard deviation.
// The arm's x is the mean part_x_mm when given, else `arm_x_mm` (entered).
RejectResult fit_reject_arm(const std::vector<TestFire>& fires, std::optional<double> arm_x_mm);

}  // namespace calibration
