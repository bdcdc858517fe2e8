#include "calibration/camera_check.hpp"

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "calibration/intrinsics.hpp"
#include "safe_input/yaml.hpp"

namespace calibration {
namespace {

std::string size_text(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }

std::string mm_text(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f", v);
  return b;
}

// The line of `key` in the file, for the message (0 when it cannot be found).
int line_of(const std::filesystem::path& file, const std::string& key) {
  const auto parsed = safe_input::parse_file(file, safe_input::Limits{kMaxCalibrationFileBytes});
  if (const auto* doc = std::get_if<safe_input::Document>(&parsed))
    if (const auto* e = doc->find(key)) return e->line;
  return 0;
}

CalibrationError at(const std::filesystem::path& file, const std::string& key, std::string expected, std::string got) {
  return CalibrationError{file, key, line_of(file, key), std::move(expected), std::move(got)};
}

}  // namespace

ViewSpanMm view_span(const Calibration& c, CameraImage camera) {
  const double w = camera.width_px, h = camera.height_px;
  std::vector<cv::Point2d> corners = {{0, 0}, {w, 0}, {0, h}, {w, h}, {w / 2, 0}, {w / 2, h}, {0, h / 2}, {w, h / 2}};
  if (c.intrinsics.present) corners = undistort_points(c.intrinsics, corners);
  const BeltFrame frame = c.belt_frame.present ? c.belt_frame.frame : BeltFrame{};
  ViewSpanMm span{1e300, -1e300};
  for (const auto& p : corners) {
    const double x = to_belt_mm(frame, p.x, p.y).x_mm;
    span.upstream_x_mm = std::min(span.upstream_x_mm, x);
    span.downstream_x_mm = std::max(span.downstream_x_mm, x);
  }
  return span;
}

std::optional<CalibrationError> check_against_camera(const Calibration& c, const std::filesystem::path& file,
                                                     CameraImage camera) {
  const std::string cam = size_text(camera.width_px, camera.height_px);
  if (const Intrinsics& k = c.intrinsics; k.present) {
    if (k.image_width != camera.width_px)
      return at(file, "intrinsics.image_width", "the camera's image size " + cam,
                size_text(k.image_width, k.image_height));
    if (k.image_height != camera.height_px)
      return at(file, "intrinsics.image_height", "the camera's image size " + cam,
                size_text(k.image_width, k.image_height));
    if (k.cx > camera.width_px) return at(file, "intrinsics.cx", "a principal point inside the " + cam + " image", mm_text(k.cx) + " px");
    if (k.cy > camera.height_px) return at(file, "intrinsics.cy", "a principal point inside the " + cam + " image", mm_text(k.cy) + " px");
  }
  if (const BeltFrameCal& b = c.belt_frame; b.present) {
    if (b.frame.axis_x_px < 0 || b.frame.axis_x_px > camera.width_px)
      return at(file, "belt_frame.axis_x_px", "the optical axis inside the " + cam + " image", mm_text(b.frame.axis_x_px) + " px");
    if (b.frame.axis_y_px < 0 || b.frame.axis_y_px > camera.height_px)
      return at(file, "belt_frame.axis_y_px", "the optical axis inside the " + cam + " image", mm_text(b.frame.axis_y_px) + " px");
  }
  if (c.reject.present) {
    const ViewSpanMm view = view_span(c, camera);
    if (c.reject.arm_x_mm <= view.downstream_x_mm) {
      const std::string where = c.reject.arm_x_mm < view.upstream_x_mm ? "upstream of the view" : "inside the view";
      return at(file, "reject.arm_x_mm",
                "a reject arm downstream of the camera's view (x above " + mm_text(view.downstream_x_mm) +
                    " mm, the view's downstream edge)",
                mm_text(c.reject.arm_x_mm) + " mm, " + where + " (" + mm_text(view.upstream_x_mm) + " to " +
                    mm_text(view.downstream_x_mm) + " mm)");
    }
  }
  return std::nullopt;
}

}  // namespace calibration
