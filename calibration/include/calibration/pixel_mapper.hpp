#pragma once
// What the cell does with a calibration: undistort, and map image pixels to belt millimetres.
#include <optional>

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
  // With the head turned to (pan, tilt): undistort, then the head's geometry when the calibration
  // has a head; a fixed camera (no head section) ignores the pose and uses the belt frame. nullopt
  // when the pixel's ray does not meet the belt.
  std::optional<BeltPointMm> to_belt_mm(cv::Point2d px, double pan_deg, double tilt_deg) const;
  const HeadModel& head() const { return head_; }
  bool has_head() const { return has_head_; }
  // Whole-image undistortion with maps built once (for the image size of the intrinsics).
  void undistort_image(const cv::Mat& in, cv::Mat& out) const;
  const BeltFrame& frame() const { return frame_; }

 private:
  Intrinsics intrinsics_;
  BeltFrame frame_;
  HeadModel head_;
  bool has_head_;
  cv::Mat map1_, map2_;
};

}  // namespace calibration
