#pragma once
// The pan/tilt head's geometry: where its axes sit relative to the belt and where the camera sits
// on it, so that a pixel maps to the right belt millimetres with the head turned, and a belt point
// to the pose that centres it.
//
// Frames. The belt frame is the cell's (x with the belt from the optical axis at the inspection
// pose, y across it as the image shows it there) completed by z pointing into the belt, so that
// it is right-handed with the image axes of a camera looking down. The camera frame is OpenCV's
// (x right, y down, z along the optical axis). The chain, camera -> belt:
//   camera_to_belt(pan, tilt) = Base * Rz(pan) * Rx(tilt) * Mount
// Base puts the head on the line: its origin is the pivot (where the pan and tilt axes meet), its
// z axis is the pan axis. Rx is about the tilting link's x axis, the tilt axis. Mount places the
// camera on the tilting link. The camera is a pinhole: points are undistorted before (intrinsics).
#include <optional>
#include <string>

#include <opencv2/core.hpp>

namespace calibration {

struct RigidMm {
  cv::Vec3d rotation_deg;  // rotation vector (axis x angle), degrees
  cv::Vec3d t_mm;          // translation, mm
};

struct HeadGeometry {
  bool present = false;
  std::string method = "board_views";  // board_views | entered
  std::string date;
  double fx_px = 1200.0, fy_px = 1200.0;  // the pinhole the geometry holds for
  double cx_px = 320.0, cy_px = 240.0;
  RigidMm base{};   // head -> belt: t_mm is the pivot in belt mm (z negative: above the belt)
  RigidMm mount{};  // camera -> tilting link
  double residual_px = 0.0;  // rms reprojection error of the calibration views
  int views = 0;
};

struct CameraPose {
  cv::Matx33d R;  // camera -> belt rotation
  cv::Vec3d centre_mm;
};

struct AimPose {
  double pan_deg = 0.0;
  double tilt_deg = 0.0;
};

// The geometry ready for use, its rotations built once (the loop maps and aims every frame).
class HeadModel {
 public:
  explicit HeadModel(const HeadGeometry& g);
  const HeadGeometry& geometry() const { return g_; }

  // The camera's pose in the belt frame with the head at (pan, tilt).
  CameraPose pose(double pan_deg, double tilt_deg) const;
  // Where the ray through an (undistorted) pixel meets the belt plane, in belt mm (x, y); nullopt
  // when the ray does not reach the belt in front of the camera.
  std::optional<cv::Point2d> to_belt(const CameraPose& pose, cv::Point2d px) const;
  // Where a belt point (x, y, 0) appears in the image; nullopt when it is behind the camera.
  std::optional<cv::Point2d> to_pixel(const CameraPose& pose, cv::Point2d belt_mm) const;
  // Belt mm (z = 0 plane) -> image px, as a homography (for rendering a view of the belt).
  cv::Matx33d image_from_belt(const CameraPose& pose) const;
  // The pose that puts the belt point at the principal point, by Newton steps from `start` (the
  // current pose: a few steps suffice while following). nullopt when it does not converge.
  std::optional<AimPose> aim_at(cv::Point2d belt_mm, AimPose start) const;
  // The pose that centres what the image shows at `px` (undistorted) with the head at `now`.
  std::optional<AimPose> aim_at_pixel(AimPose now, cv::Point2d px) const;

 private:
  std::optional<cv::Vec2d> aim_error(cv::Point2d belt_mm, AimPose a) const;
  std::optional<cv::Matx22d> error_jacobian(cv::Point2d belt_mm, AimPose a) const;

  HeadGeometry g_;
  cv::Matx33d base_, mount_;
};

// A straight-down camera on a head whose pan axis runs across the belt (so pan follows the belt),
// with the pivot `pivot_height_mm` above the optical axis' meeting point and the camera
// `camera_below_pivot_mm` below the pivot: the simulated line's head, and a starting point.
HeadGeometry down_looking_head(double fx_px, double fy_px, double cx_px, double cy_px,
                               double pivot_height_mm, double camera_below_pivot_mm);

cv::Matx33d rotation_from_deg(const cv::Vec3d& rotation_deg);
cv::Vec3d deg_from_rotation(const cv::Matx33d& R);

}  // namespace calibration
