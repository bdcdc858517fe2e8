#pragma once
// The belt frame (px/mm, axis, travel direction) from a chessboard lying on the belt or from a
// reference part of known size. The camera looks straight down at the belt: the frame is a
// similarity (one scale), and the fit residual shows how far that holds.
#include <string>

#include <opencv2/core.hpp>

#include "calibration/calibration.hpp"
#include "calibration/intrinsics.hpp"

namespace calibration {

// Which image direction the belt moves towards.
enum class Travel { plus_x, minus_x, plus_y, minus_y };

struct ScaleResult {
  BeltFrameCal cal;       // present = false on failure
  double residual_mm = 0.0;
  std::string error;
};

// `intrinsics` may be absent (present = false): then no undistortion, axis = image centre.
ScaleResult scale_from_chessboard(const cv::Mat& gray, const BoardSpec& board,
                                  const Intrinsics& intrinsics, Travel travel);

enum class PartShape { rectangle, ellipse };

// A reference part of known size, contrasting with the belt. The scale comes from its area
// (measured with subpixel partial-pixel coverage), the orientation from its long axis.
ScaleResult scale_from_reference_part(const cv::Mat& gray, double size_x_mm, double size_y_mm,
                                      PartShape shape, const Intrinsics& intrinsics, Travel travel);

}  // namespace calibration
