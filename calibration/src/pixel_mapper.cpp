#include "calibration/pixel_mapper.hpp"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "calibration/intrinsics.hpp"

namespace calibration {

PixelMapper::PixelMapper(const Calibration& cal) : intrinsics_(cal.intrinsics), head_(cal.head), has_head_(cal.head.present) {
  if (cal.belt_frame.present) frame_ = cal.belt_frame.frame;
  if (intrinsics_.present) {
    const cv::Matx33d K = camera_matrix(intrinsics_);
    cv::initUndistortRectifyMap(K, dist_coeffs(intrinsics_), cv::noArray(), K,
                                cv::Size(intrinsics_.image_width, intrinsics_.image_height),
                                CV_16SC2, map1_, map2_);
  }
}

cv::Point2d PixelMapper::undistort(cv::Point2d px) const {
  return undistort_points(intrinsics_, {px}).front();
}

BeltPointMm PixelMapper::to_belt_mm(cv::Point2d px) const {
  const cv::Point2d u = undistort(px);
  return calibration::to_belt_mm(frame_, u.x, u.y);
}

std::optional<BeltPointMm> PixelMapper::to_belt_mm(cv::Point2d px, double pan_deg,
                                                   double tilt_deg) const {
  if (!has_head_) return to_belt_mm(px);
  const auto p = head_.to_belt(head_.pose(pan_deg, tilt_deg), undistort(px));
  if (!p) return std::nullopt;
  return BeltPointMm{p->x, p->y};
}

void PixelMapper::undistort_image(const cv::Mat& in, cv::Mat& out) const {
  if (map1_.empty() || in.size() != map1_.size()) {
    out = in.clone();
    return;
  }
  cv::remap(in, out, map1_, map2_, cv::INTER_LINEAR);
}

}  // namespace calibration
