#include "calibration/head_geometry.hpp"

#include <cmath>
#include <numbers>

#include <opencv2/calib3d.hpp>

namespace calibration {
namespace {

constexpr double kRad = std::numbers::pi / 180.0;

cv::Matx33d rot_z(double deg) {
  const double c = std::cos(deg * kRad), s = std::sin(deg * kRad);
  return {c, -s, 0, s, c, 0, 0, 0, 1};
}

cv::Matx33d rot_x(double deg) {
  const double c = std::cos(deg * kRad), s = std::sin(deg * kRad);
  return {1, 0, 0, 0, c, -s, 0, s, c};
}

}  // namespace

cv::Matx33d rotation_from_deg(const cv::Vec3d& rotation_deg) {
  cv::Matx33d R;
  cv::Rodrigues(rotation_deg * kRad, R);
  return R;
}

cv::Vec3d deg_from_rotation(const cv::Matx33d& R) {
  cv::Vec3d r;
  cv::Rodrigues(R, r);
  return r * (1.0 / kRad);
}

HeadModel::HeadModel(const HeadGeometry& g)
    : g_(g), base_(rotation_from_deg(g.base.rotation_deg)), mount_(rotation_from_deg(g.mount.rotation_deg)) {}

CameraPose HeadModel::pose(double pan_deg, double tilt_deg) const {
  const cv::Matx33d link = base_ * rot_z(pan_deg) * rot_x(tilt_deg);
  return {link * mount_, g_.base.t_mm + link * g_.mount.t_mm};
}

std::optional<cv::Point2d> HeadModel::to_belt(const CameraPose& pose, cv::Point2d px) const {
  const cv::Vec3d ray_cam((px.x - g_.cx_px) / g_.fx_px, (px.y - g_.cy_px) / g_.fy_px, 1.0);
  const cv::Vec3d ray = pose.R * ray_cam;
  if (std::abs(ray[2]) < 1e-12) return std::nullopt;
  const double s = -pose.centre_mm[2] / ray[2];
  if (!(s > 0)) return std::nullopt;
  return cv::Point2d(pose.centre_mm[0] + s * ray[0], pose.centre_mm[1] + s * ray[1]);
}

std::optional<cv::Point2d> HeadModel::to_pixel(const CameraPose& pose, cv::Point2d belt_mm) const {
  const cv::Vec3d p = pose.R.t() * (cv::Vec3d(belt_mm.x, belt_mm.y, 0.0) - pose.centre_mm);
  if (!(p[2] > 1e-9)) return std::nullopt;
  return cv::Point2d(g_.cx_px + g_.fx_px * p[0] / p[2], g_.cy_px + g_.fy_px * p[1] / p[2]);
}

cv::Matx33d HeadModel::image_from_belt(const CameraPose& pose) const {
  // belt (x, y, 0) -> camera: Rt * (x, y, 0) - Rt * C; then K.
  const cv::Matx33d Rt = pose.R.t();
  const cv::Vec3d t = -(Rt * pose.centre_mm);
  const cv::Matx33d M(Rt(0, 0), Rt(0, 1), t[0], Rt(1, 0), Rt(1, 1), t[1], Rt(2, 0), Rt(2, 1), t[2]);
  const cv::Matx33d K(g_.fx_px, 0, g_.cx_px, 0, g_.fy_px, g_.cy_px, 0, 0, 1);
  return K * M;
}

// Image offset of the belt point from the principal point at a pose (nullopt: not in front).
std::optional<cv::Vec2d> HeadModel::aim_error(cv::Point2d belt_mm, AimPose a) const {
  const auto px = to_pixel(pose(a.pan_deg, a.tilt_deg), belt_mm);
  if (!px) return std::nullopt;
  return cv::Vec2d(px->x - g_.cx_px, px->y - g_.cy_px);
}

// d(px error)/d(pose), by central differences (the model is smooth; 0.01 deg steps).
std::optional<cv::Matx22d> HeadModel::error_jacobian(cv::Point2d belt_mm, AimPose a) const {
  constexpr double h = 0.01;
  const auto pp = aim_error(belt_mm, {a.pan_deg + h, a.tilt_deg});
  const auto pm = aim_error(belt_mm, {a.pan_deg - h, a.tilt_deg});
  const auto tp = aim_error(belt_mm, {a.pan_deg, a.tilt_deg + h});
  const auto tm = aim_error(belt_mm, {a.pan_deg, a.tilt_deg - h});
  if (!pp || !pm || !tp || !tm) return std::nullopt;
  const cv::Vec2d dp = (*pp - *pm) * (0.5 / h), dt = (*tp - *tm) * (0.5 / h);
  return cv::Matx22d(dp[0], dt[0], dp[1], dt[1]);
}

std::optional<AimPose> HeadModel::aim_at(cv::Point2d belt_mm, AimPose start) const {
  constexpr int kMaxSteps = 12;
  constexpr double kDonePx = 1e-6;
  AimPose a = start;
  for (int step = 0; step < kMaxSteps; ++step) {
    const auto e = aim_error(belt_mm, a);
    if (!e) return std::nullopt;
    if (std::hypot((*e)[0], (*e)[1]) < kDonePx) return a;
    const auto J = error_jacobian(belt_mm, a);
    if (!J || std::abs(cv::determinant(*J)) < 1e-12) return std::nullopt;
    const cv::Vec2d d = J->inv() * (*e);
    // A step is at most 20 degrees: far from the answer the model is not linear.
    const double len = std::hypot(d[0], d[1]), k = len > 20.0 ? 20.0 / len : 1.0;
    a.pan_deg -= k * d[0];
    a.tilt_deg -= k * d[1];
  }
  const auto e = aim_error(belt_mm, a);
  if (e && std::hypot((*e)[0], (*e)[1]) < 0.01) return a;
  return std::nullopt;
}

std::optional<AimPose> HeadModel::aim_at_pixel(AimPose now, cv::Point2d px) const {
  const auto on_belt = to_belt(pose(now.pan_deg, now.tilt_deg), px);
  if (!on_belt) return std::nullopt;
  return aim_at(*on_belt, now);
}

HeadGeometry down_looking_head(double fx_px, double fy_px, double cx_px, double cy_px,
                               double pivot_height_mm, double camera_below_pivot_mm) {
  HeadGeometry g;
  g.present = true;
  g.method = "entered";
  g.fx_px = fx_px;
  g.fy_px = fy_px;
  g.cx_px = cx_px;
  g.cy_px = cy_px;
  // Head x = belt x (the tilt axis at pan 0), head z = belt y (the pan axis across the belt).
  const cv::Matx33d B(1, 0, 0, 0, 0, 1, 0, -1, 0);
  g.base.rotation_deg = deg_from_rotation(B);
  g.base.t_mm = cv::Vec3d(0, 0, -pivot_height_mm);
  g.mount.rotation_deg = deg_from_rotation(B.t());  // the camera looks down at pose (0, 0)
  g.mount.t_mm = B.t() * cv::Vec3d(0, 0, camera_below_pivot_mm);
  return g;
}

}  // namespace calibration
