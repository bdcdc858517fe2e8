#pragma once
// The belt frame: pixels to belt millimetres. x runs with the belt from the camera's optical axis,
// y across it. A part's belt coordinate is fixed once seen; later it is that plus the belt travel.
#include <cmath>
#include <numbers>

namespace calibration {

struct BeltFrame {
  double px_per_mm = 3.0;      // image scale on the belt plane
  double axis_x_px = 320.0;    // optical axis in the image (principal point), pixels
  double axis_y_px = 240.0;
  int travel_sign_x = +1;      // +1: the belt moves towards +x in the image
  // Rotation of the belt's axes in the image (camera mounting), counter-clockwise in image
  // coordinates (x right, y down). 0 keeps the plain axis-aligned mapping.
  double travel_angle_deg = 0.0;
};

struct BeltPointMm {
  double x_mm = 0.0;
  double y_mm = 0.0;
};

// Image point -> belt-plane millimetres relative to the optical axis (no lens distortion here;
// undistortion happens before, with the intrinsics).
inline BeltPointMm to_belt_mm(const BeltFrame& f, double x_px, double y_px) {
  const double a = f.travel_angle_deg * (std::numbers::pi / 180.0);
  const double c = std::cos(a), s = std::sin(a);
  const double dx = x_px - f.axis_x_px, dy = y_px - f.axis_y_px;
  return {f.travel_sign_x * (c * dx + s * dy) / f.px_per_mm, (-s * dx + c * dy) / f.px_per_mm};
}

inline void to_image_px(const BeltFrame& f, BeltPointMm p, double& x_px, double& y_px) {
  const double a = f.travel_angle_deg * (std::numbers::pi / 180.0);
  const double c = std::cos(a), s = std::sin(a);
  const double u = f.travel_sign_x * p.x_mm * f.px_per_mm, v = p.y_mm * f.px_per_mm;
  x_px = f.axis_x_px + c * u - s * v;
  y_px = f.axis_y_px + s * u + c * v;
}

}  // namespace calibration
