#pragma once
// A calibration checked against the camera it will be used with. The composition root calls this
// once, after load_calibration and before anything is built from the calibration (the
// undistortion maps are as large as the image the intrinsics were measured for: a file claiming
// 20000x20000 would have gigabytes allocated for a 640x480 camera).
#include <filesystem>
#include <optional>

#include "calibration/calibration.hpp"

namespace calibration {

struct CameraImage {
  int width_px = 0;
  int height_px = 0;
};

// The view's extent along the belt: belt x (mm from the optical axis) of its upstream and
// downstream edges, from the image corners through the lens and the belt frame.
struct ViewSpanMm {
  double upstream_x_mm = 0.0;
  double downstream_x_mm = 0.0;
};
ViewSpanMm view_span(const Calibration& c, CameraImage camera);

// Refuses, naming the file, key and line: intrinsics measured for another image size (or a
// principal point outside the image), a belt frame whose optical axis is outside the image, and
// a reject arm that is not downstream of the view (a part must leave the view, judged, before it
// reaches the arm). std::nullopt: the calibration fits this camera.
std::optional<CalibrationError> check_against_camera(const Calibration& c, const std::filesystem::path& file,
                                                     CameraImage camera);

}  // namespace calibration
