// A calibration checked against the camera it is used with: the image size of its intrinsics, the
// optical axis of its belt frame, and the reject arm downstream of the view.
#include <doctest/doctest.h>

#include <unistd.h>

#include <cmath>

#include <opencv2/calib3d.hpp>

#include "calibration/camera_check.hpp"

namespace fs = std::filesystem;
using calibration::CameraImage;

namespace {

struct TempFile {
  fs::path path = fs::temp_directory_path() / ("cell-camera-check-" + std::to_string(getpid()) + ".yaml");
  ~TempFile() {
    std::error_code ec;
    fs::remove(path, ec);
  }
};

calibration::Calibration sample() {
  calibration::Calibration c;
  c.date = "2026-12-13T06:00:00Z";
  auto& k = c.intrinsics;
  k.present = true;
  k.image_width = 640, k.image_height = 480;
  k.fx = 800, k.fy = 800, k.cx = 320, k.cy = 240;
  k.rms_px = 0.1;
  c.belt_frame.present = true;
  c.belt_frame.frame = calibration::BeltFrame{};  // 3 px/mm, axis at the image centre
  c.belt_frame.residual_px = 0.05;
  c.reject.present = true;
  c.reject.latency_ms = 12.0;
  c.reject.jitter_ms = 0.5;
  c.reject.arm_x_mm = 300.0;
  return c;
}

// Saves `c`, loads it back (as the composition root has it) and checks it against the camera.
std::optional<calibration::CalibrationError> check(const calibration::Calibration& c, CameraImage cam, TempFile& f) {
  REQUIRE(calibration::save_calibration(f.path, c).empty());
  const auto loaded = calibration::load_calibration(f.path);
  REQUIRE(loaded.has_value());
  return calibration::check_against_camera(loaded.value(), f.path, cam);
}

}  // namespace

TEST_CASE("a calibration made for this camera passes") {
  TempFile f;
  CHECK_FALSE(check(sample(), {640, 480}, f).has_value());
}

TEST_CASE("intrinsics measured for another image size are refused before any map is built") {
  TempFile f;
  auto c = sample();
  c.intrinsics.image_width = c.intrinsics.image_height = 20000;
  c.intrinsics.cx = c.intrinsics.cy = 10000;
  const auto e = check(c, {640, 480}, f);
  REQUIRE(e.has_value());
  CHECK(e->key == "intrinsics.image_width");
  CHECK(e->line > 0);
  CHECK(e->message().find(f.path.string() + ":" + std::to_string(e->line) +
                          ": intrinsics.image_width: expected the camera's image size 640x480, got 20000x20000") == 0);
  c = sample();
  c.intrinsics.image_height = 400;
  CHECK(check(c, {640, 480}, f)->key == "intrinsics.image_height");
  c = sample();
  c.intrinsics.cx = 700;
  CHECK(check(c, {640, 480}, f)->key == "intrinsics.cx");
}

TEST_CASE("a belt frame whose optical axis is outside the image is refused") {
  TempFile f;
  auto c = sample();
  c.belt_frame.frame.axis_x_px = 900;
  const auto e = check(c, {640, 480}, f);
  REQUIRE(e.has_value());
  CHECK(e->key == "belt_frame.axis_x_px");
}

TEST_CASE("the view's span along the belt agrees with the pixels mapped by hand") {
  auto c = sample();
  c.intrinsics.present = false;
  const auto span = calibration::view_span(c, {640, 480});
  CHECK(span.upstream_x_mm == doctest::Approx(-320.0 / 3.0));
  CHECK(span.downstream_x_mm == doctest::Approx(320.0 / 3.0));
  c.belt_frame.frame.travel_sign_x = -1;  // the belt runs the other way in the image
  const auto mirrored = calibration::view_span(c, {640, 480});
  CHECK(mirrored.downstream_x_mm == doctest::Approx(320.0 / 3.0));
  // With a lens: the corners undistorted by OpenCV, then through the belt frame.
  c = sample();
  c.intrinsics.dist = {-0.2, 0.05, 0, 0, 0};
  std::vector<cv::Point2d> corners = {{0, 0}, {640, 0}, {0, 480}, {640, 480}};
  std::vector<cv::Point2d> und;
  const cv::Matx33d K(800, 0, 320, 0, 800, 240, 0, 0, 1);
  cv::undistortPoints(corners, und, K, std::vector<double>{-0.2, 0.05, 0, 0, 0}, cv::noArray(), K);
  double top = -1e9;
  for (const auto& p : und) top = std::max(top, (p.x - 320.0) / 3.0);
  CHECK(calibration::view_span(c, {640, 480}).downstream_x_mm >= top - 1e-6);
}

TEST_CASE("a reject arm upstream of the view or inside it is refused; downstream of it is taken") {
  TempFile f;
  auto c = sample();
  for (double x : {-300.0, -106.0, 0.0, 50.0, 106.0}) {
    CAPTURE(x);
    c.reject.arm_x_mm = x;
    const auto e = check(c, {640, 480}, f);
    REQUIRE(e.has_value());
    CHECK(e->key == "reject.arm_x_mm");
    CHECK(e->line > 0);
    CHECK(e->expected.rfind("a reject arm downstream of the camera's view", 0) == 0);
    CHECK(e->got.find(x < -107 ? "upstream of the view" : "inside the view") != std::string::npos);
  }
  c.reject.arm_x_mm = 120.0;
  CHECK_FALSE(check(c, {640, 480}, f).has_value());
  // A larger image reaches further down the belt: the same arm is inside it.
  c.intrinsics.present = false;
  CHECK(check(c, {1280, 480}, f)->key == "reject.arm_x_mm");
}
