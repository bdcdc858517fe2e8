#pragma once
// The belt frame: pixels to belt millimetres. x runs with the belt from the camera's optical axis,
// y across it. A part's belt coordinate is fixed once seen; later it is that plus the belt travel.
namespace calibration {

struct BeltFrame {
  double px_per_mm = 3.0;      // image scale on the belt plane
  double axis_x_px = 320.0;    // optical axis in the image (principal point), pixels
  double axis_y_px = 240.0;
  int travel_sign_x = +1;      // +1: the belt moves towards +x in the image
};

struct BeltPointMm {
  double x_mm = 0.0;
  double y_mm = 0.0;
};

// Image point -> belt-plane millimetres relative to the optical axis (no lens distortion here;
// undistortion happens before, with the intrinsics).
inline BeltPointMm to_belt_mm(const BeltFrame& f, double x_px, double y_px) {
  return {f.travel_sign_x * (x_px - f.axis_x_px) / f.px_per_mm, (y_px - f.axis_y_px) / f.px_per_mm};
}

inline void to_image_px(const BeltFrame& f, BeltPointMm p, double& x_px, double& y_px) {
  x_px = f.axis_x_px + f.travel_sign_x * p.x_mm * f.px_per_mm;
  y_px = f.axis_y_px + p.y_mm * f.px_per_mm;
}

}  // namespace calibration
