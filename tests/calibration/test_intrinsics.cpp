// Intrinsics recovered from chessboard images rendered here with known intrinsics and
// distortion (board_renderer): focal length within 0.5 %, reprojection error under 0.2 px.
#include <doctest/doctest.h>

#include <cstdlib>
#include <iostream>

#include "board_renderer.hpp"
#include "calibration/intrinsics.hpp"
#include "calibration/pixel_mapper.hpp"

#include <opencv2/calib3d.hpp>

using namespace calib_test;

namespace {

struct Pose {
  double rx, ry, rz, ox, oy, z;
};

const calibration::BoardSpec kBoard{9, 6, 15.0};

std::vector<calibration::NamedImage> rendered_set(const RayMap& rays) {
  const Pose poses[] = {
      {20, 0, 5, 0, 0, 420},      {-20, 0, -5, 10, 0, 420},   {0, 25, 3, 0, 10, 430},
      {0, -25, -3, -10, 0, 430},  {15, 15, 10, 45, 35, 450},  {-15, 15, -10, -45, 35, 450},
      {15, -15, 0, 45, -35, 450}, {-15, -15, 5, -45, -35, 450}, {30, 0, 0, 0, 0, 480},
      {0, 30, 0, 0, 0, 480},      {5, 5, 40, 0, 0, 400},      {-10, 20, -30, 30, -20, 500},
  };
  std::vector<calibration::NamedImage> set;
  std::uint64_t seed = 1;
  for (const Pose& p : poses) {
    cv::Vec3d r, t;
    board_pose(kBoard, p.rx, p.ry, p.rz, p.ox, p.oy, p.z, r, t);
    set.push_back({"board" + std::to_string(seed) + ".png", render_board(rays, kBoard, r, t, 1.5, seed)});
    ++seed;
  }
  set.push_back({"blank.png", cv::Mat(rays.camera().size, CV_8UC1, cv::Scalar(128))});
  cv::Vec3d r, t;
  board_pose(kBoard, 0, 0, 0, 160, 0, 420, r, t);  // half out of the frame
  set.push_back({"cut.png", render_board(rays, kBoard, r, t, 1.5, 99)});
  return set;
}

}  // namespace

TEST_CASE("intrinsics_from_rendered_chessboards_match_the_truth") {
  const TrueCamera truth;
  const RayMap rays(truth, 2);
  const auto images = rendered_set(rays);
  const auto res = calibration::calibrate_intrinsics(images, kBoard);
  REQUIRE_MESSAGE(res.error.empty(), res.error);
  const calibration::Intrinsics& k = res.intrinsics;
  const double fx_err = 100.0 * std::abs(k.fx - truth.fx) / truth.fx;
  const double fy_err = 100.0 * std::abs(k.fy - truth.fy) / truth.fy;
  if (std::getenv("CELL_PRINT_CALIBRATION") != nullptr) {
    std::cout << "intrinsics: fx " << k.fx << " (" << fx_err << " %), fy " << k.fy << " (" << fy_err
              << " %), cx " << k.cx << " (true " << truth.cx << "), cy " << k.cy << " (true "
              << truth.cy << "), k1 " << k.dist[0] << " (true " << truth.dist[0] << "), rms "
              << k.rms_px << " px over " << k.per_image.size() << " images\n";
    for (const auto& p : k.per_image) std::cout << "  " << p.image << " " << p.rms_px << " px\n";
    for (const auto& r : k.refused_images) std::cout << "  refused " << r << "\n";
  }
  CHECK(fx_err < 0.5);
  CHECK(fy_err < 0.5);
  CHECK(k.rms_px < 0.2);
  CHECK(std::abs(k.cx - truth.cx) < 2.0);
  CHECK(std::abs(k.cy - truth.cy) < 2.0);
  CHECK(k.dist[0] == doctest::Approx(truth.dist[0]).epsilon(0.1));
  REQUIRE(k.per_image.size() == 12);
  for (const auto& p : k.per_image) CHECK(p.rms_px < 0.3);
  CHECK(k.refused_images == std::vector<std::string>{"blank.png", "cut.png"});

  // The lens model straightens the image: points seen through the true lens and undistorted
  // with the estimate sit where an ideal camera sees them, up to a homography (a principal
  // point shift trades against a small camera rotation, which the belt frame then absorbs).
  std::vector<cv::Point2d> seen_all, ideal_all;
  // Over the part of the image the boards covered (extrapolating a lens model is guesswork).
  for (double x = -100; x <= 100; x += 25)
    for (double y = -75; y <= 75; y += 25) {
      std::vector<cv::Point3d> obj{{x, y, 400.0}};
      std::vector<cv::Point2d> seen;
      cv::projectPoints(obj, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), truth.K(), truth.D(), seen);
      seen_all.push_back(seen.front());
      ideal_all.emplace_back(truth.fx * x / 400.0 + truth.cx, truth.fy * y / 400.0 + truth.cy);
    }
  const auto undistorted = calibration::undistort_points(k, seen_all);
  const cv::Mat H = cv::findHomography(undistorted, ideal_all, 0);
  REQUIRE_FALSE(H.empty());
  std::vector<cv::Point2d> mapped;
  cv::perspectiveTransform(undistorted, mapped, H);
  double worst = 0.0;
  for (std::size_t i = 0; i < mapped.size(); ++i)
    worst = std::max(worst, cv::norm(mapped[i] - ideal_all[i]));
  if (std::getenv("CELL_PRINT_CALIBRATION") != nullptr)
    std::cout << "  worst undistortion error over the covered field: " << worst << " px\n";
  CHECK(worst < 0.3);
}

TEST_CASE("too_few_boards_is_an_error_listing_the_refused_images") {
  const TrueCamera truth;
  const RayMap rays(truth, 1);
  std::vector<calibration::NamedImage> images;
  cv::Vec3d r, t;
  board_pose(kBoard, 10, 0, 0, 0, 0, 420, r, t);
  images.push_back({"one.png", render_board(rays, kBoard, r, t, 1.0, 1)});
  images.push_back({"blank.png", cv::Mat(truth.size, CV_8UC1, cv::Scalar(10))});
  const auto res = calibration::calibrate_intrinsics(images, kBoard);
  CHECK_FALSE(res.intrinsics.present);
  CHECK(res.error.find("at least 5 images, got 1") != std::string::npos);
  CHECK(res.intrinsics.refused_images == std::vector<std::string>{"blank.png"});
}
