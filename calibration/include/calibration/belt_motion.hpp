#pragma once
// Belt speed from a part tracked across frames, and the encoder's mm per count when present.
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "calibration/calibration.hpp"

namespace calibration {

struct TrackSample {
  double t_s = 0.0;                   // frame exposure time
  double x_mm = 0.0;                  // part position along the belt (belt frame)
  std::optional<double> count;        // encoder count at the exposure, when there is an encoder
};

struct LineFit {
  double slope = 0.0;
  double intercept = 0.0;
  double rms = 0.0;  // of the residuals
};

// Least squares y = slope * x + intercept. Needs two distinct x.
std::optional<LineFit> fit_line(const std::vector<double>& x, const std::vector<double>& y);

struct MotionResult {
  BeltMotion motion;  // present = false on failure
  std::string error;
};

MotionResult fit_belt_motion(const std::vector<TrackSample>& samples);

// Centroid of the largest blob (Otsu threshold, the minority class) not touching the border.
std::optional<cv::Point2d> find_part_centroid(const cv::Mat& gray);

}  // namespace calibration
