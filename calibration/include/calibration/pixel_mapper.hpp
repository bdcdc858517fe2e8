#pragma once
// What the cell does with a calibration: undistort, and map image pixels to belt millimetres.
#include <opencv2/core.hpp>

#include "calibration/belt_frame.hpp"
#include "calibration/calibration.hpp"

namespace calibration {

class PixelMapper {
 public:
  // Uses the intrinsics when present (else no undistortion) and the belt frame when present
  // (else the BeltFrame defaults).
  explicit PixelMapper(const Calibration& cal);

  cv::Point2d undistort(cv::Point2d px) const;
  BeltPointMm to_belt_mm(cv::Point2d px) const;  // undistort, then the belt frame
  // Whole-image undistortion with maps built once (for the image size of the intrinsics).
  void undistort_image(const cv::Mat& in, cv::Mat& out) const;
  const BeltFrame& frame() const { return frame_; }

 private:
  Intrinsics intrinsics_;
  BeltFrame frame_;
  cv::Mat map1_, map2_;
};

}  // namespace calibration
