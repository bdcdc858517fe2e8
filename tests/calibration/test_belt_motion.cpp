#include <doctest/doctest.h>

#include <random>

#include <opencv2/imgproc.hpp>

#include "calibration/belt_frame.hpp"
#include "calibration/belt_motion.hpp"

TEST_CASE("belt_speed_and_mm_per_count_from_a_part_tracked_across_frames") {
  // A disc moving at 250 mm/s under a camera of 3 px/mm, 40 frames 10 ms apart; an encoder of
  // 0.05 mm per count whose count is read with +-1 count of jitter.
  const calibration::BeltFrame frame;  // 3 px/mm, axis at (320, 240)
  const double speed = 250.0, mm_per_count = 0.05;
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> jitter(-1, 1);
  std::vector<calibration::TrackSample> samples;
  for (int i = 0; i < 40; ++i) {
    const double t = 0.01 * i;
    const double x_mm = -50.0 + speed * t;
    cv::Mat img(480, 640, CV_8UC1, cv::Scalar(40));
    double xp = 0, yp = 0;
    calibration::to_image_px(frame, {x_mm, 5.0}, xp, yp);
    // 8x subpixel position so the centroid sees fractional motion.
    cv::circle(img, cv::Point(static_cast<int>(xp * 8), static_cast<int>(yp * 8)), 8 * 20,
               cv::Scalar(200), cv::FILLED, cv::LINE_AA, 3);
    const auto c = calibration::find_part_centroid(img);
    REQUIRE(c.has_value());
    const auto mm = calibration::to_belt_mm(frame, c->x, c->y);
    CHECK(mm.y_mm == doctest::Approx(5.0).epsilon(0.02));
    samples.push_back({t, mm.x_mm, x_mm / mm_per_count + jitter(rng)});
  }
  const auto res = calibration::fit_belt_motion(samples);
  REQUIRE_MESSAGE(res.error.empty(), res.error);
  CHECK(res.motion.speed_mm_per_s == doctest::Approx(speed).epsilon(0.002));
  CHECK(res.motion.mm_per_count == doctest::Approx(mm_per_count).epsilon(0.002));
  CHECK(res.motion.residual_mm < 0.1);
  CHECK(res.motion.samples == 40);
}

TEST_CASE("belt_fit_refuses_too_few_or_incomplete_samples") {
  CHECK_FALSE(calibration::fit_belt_motion({{0.0, 1.0, {}}, {0.1, 2.0, {}}}).motion.present);
  const auto partial = calibration::fit_belt_motion({{0.0, 1.0, 10.0}, {0.1, 2.0, {}}, {0.2, 3.0, 30.0}});
  CHECK_FALSE(partial.motion.present);
  CHECK(partial.error.find("encoder count with every position") != std::string::npos);
  CHECK_FALSE(calibration::find_part_centroid(cv::Mat(100, 100, CV_8UC1, cv::Scalar(3))).has_value());
}
