// px/mm and the belt frame from a chessboard lying on the belt and from a reference part.
#include <doctest/doctest.h>

#include <cstdlib>
#include <iostream>
#include <numbers>

#include "board_renderer.hpp"
#include "calibration/belt_scale.hpp"
#include "calibration/pixel_mapper.hpp"

#include <opencv2/calib3d.hpp>

using namespace calib_test;

namespace {

calibration::Intrinsics true_intrinsics(const TrueCamera& c) {
  calibration::Intrinsics k;
  k.present = true;
  k.image_width = c.size.width;
  k.image_height = c.size.height;
  k.fx = c.fx, k.fy = c.fy, k.cx = c.cx, k.cy = c.cy;
  k.dist = c.dist;
  return k;
}

struct Rect {
  double w_mm, h_mm, angle_deg;
};
double rect_texture(double u, double v, const void* ctx) {
  const auto& r = *static_cast<const Rect*>(ctx);
  const double a = r.angle_deg * std::numbers::pi / 180.0;
  const double x = std::cos(a) * u + std::sin(a) * v, y = -std::sin(a) * u + std::cos(a) * v;
  return (std::abs(x) <= r.w_mm / 2 && std::abs(y) <= r.h_mm / 2) ? 210.0 : 40.0;
}

}  // namespace

TEST_CASE("px_per_mm_from_a_chessboard_on_the_belt_within_0_2_percent") {
  const TrueCamera truth;
  const RayMap rays(truth, 2);
  const calibration::BoardSpec board{9, 6, 15.0};
  const double belt_z_mm = 400.0;
  cv::Vec3d r, t;
  board_pose(board, 0, 0, 4.0, 5.0, -3.0, belt_z_mm, r, t);  // flat on the belt, turned 4 deg
  const cv::Mat img = render_board(rays, board, r, t, 1.5, 7);
  const auto res = calibration::scale_from_chessboard(img, board, true_intrinsics(truth),
                                                      calibration::Travel::plus_x);
  REQUIRE_MESSAGE(res.error.empty(), res.error);
  const double truth_px_per_mm = truth.fx / belt_z_mm;
  const double err = 100.0 * std::abs(res.cal.frame.px_per_mm - truth_px_per_mm) / truth_px_per_mm;
  if (std::getenv("CELL_PRINT_CALIBRATION") != nullptr)
    std::cout << "scale (chessboard): " << res.cal.frame.px_per_mm << " px/mm, true "
              << truth_px_per_mm << " (" << err << " %), angle " << res.cal.frame.travel_angle_deg
              << " deg, residual " << res.cal.residual_px << " px\n";
  CHECK(err < 0.2);
  CHECK(res.cal.frame.travel_angle_deg == doctest::Approx(4.0).epsilon(0.01));
  CHECK(res.cal.residual_px < 0.2);
  CHECK(res.cal.frame.axis_x_px == truth.cx);

  // Through the whole mapping: a belt point seen through the true lens lands within 0.1 mm.
  calibration::Calibration cal;
  cal.intrinsics = true_intrinsics(truth);
  cal.belt_frame = res.cal;
  const calibration::PixelMapper mapper(cal);
  for (double x : {-60.0, 0.0, 60.0})
    for (double y : {-40.0, 40.0}) {
      // Belt point (x along, y across) relative to the axis, in the camera frame at z = 400.
      const double a = 4.0 * std::numbers::pi / 180.0;
      std::vector<cv::Point3d> obj{{std::cos(a) * x - std::sin(a) * y, std::sin(a) * x + std::cos(a) * y, belt_z_mm}};
      std::vector<cv::Point2d> seen;
      cv::projectPoints(obj, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), truth.K(), truth.D(), seen);
      const auto mm = mapper.to_belt_mm(seen.front());
      CHECK(mm.x_mm == doctest::Approx(x).epsilon(0.003));
      CHECK(mm.y_mm == doctest::Approx(y).epsilon(0.003));
    }
}

TEST_CASE("travel_direction_sets_the_sign_and_quarter_turn") {
  const TrueCamera truth;
  const RayMap rays(truth, 1);
  const calibration::BoardSpec board{9, 6, 15.0};
  cv::Vec3d r, t;
  board_pose(board, 0, 0, -2.0, 0, 0, 400, r, t);
  const cv::Mat img = render_board(rays, board, r, t, 0.0, 1);
  const auto k = true_intrinsics(truth);
  const auto minus_x = calibration::scale_from_chessboard(img, board, k, calibration::Travel::minus_x);
  REQUIRE(minus_x.error.empty());
  CHECK(minus_x.cal.frame.travel_sign_x == -1);
  CHECK(minus_x.cal.frame.travel_angle_deg == doctest::Approx(-2.0).epsilon(0.02));
  const auto plus_y = calibration::scale_from_chessboard(img, board, k, calibration::Travel::plus_y);
  CHECK(plus_y.cal.frame.travel_angle_deg == doctest::Approx(88.0).epsilon(0.01));
  CHECK(calibration::scale_from_chessboard(cv::Mat(480, 640, CV_8UC1, cv::Scalar(0)), board, k,
                                           calibration::Travel::plus_x)
            .error.find("found none") != std::string::npos);
}

TEST_CASE("px_per_mm_from_a_reference_part_of_known_size_within_0_2_percent") {
  TrueCamera ideal;  // no lens distortion: intrinsics not needed
  ideal.dist = {0, 0, 0, 0, 0};
  const RayMap rays(ideal, 3);
  const double z_mm = 320.0;  // 2.5 px/mm
  Rect part{40.0, 25.0, 7.0};
  const cv::Mat img = render_plane(rays, cv::Vec3d(0, 0, 0), cv::Vec3d(3.0, -2.0, z_mm),
                                   rect_texture, &part, 1.5, 3);
  const auto res = calibration::scale_from_reference_part(img, 40.0, 25.0,
                                                          calibration::PartShape::rectangle,
                                                          calibration::Intrinsics{},
                                                          calibration::Travel::plus_x);
  REQUIRE_MESSAGE(res.error.empty(), res.error);
  const double truth = ideal.fx / z_mm;
  const double err = 100.0 * std::abs(res.cal.frame.px_per_mm - truth) / truth;
  if (std::getenv("CELL_PRINT_CALIBRATION") != nullptr)
    std::cout << "scale (reference part): " << res.cal.frame.px_per_mm << " px/mm, true " << truth
              << " (" << err << " %), angle " << res.cal.frame.travel_angle_deg << " deg, residual "
              << res.cal.residual_px << " px\n";
  CHECK(err < 0.2);
  CHECK(res.cal.frame.travel_angle_deg == doctest::Approx(7.0).epsilon(0.03));
  CHECK(res.cal.residual_px < 0.5);
}
