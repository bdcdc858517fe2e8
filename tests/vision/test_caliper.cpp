// The edge caliper: where a part ends along the travel, read from the image, on synthetic belts
// with noise (a seeded generator), a shaded rim darker than the belt, and specks.
#include <doctest/doctest.h>

#include <random>

#include <opencv2/imgproc.hpp>

#include "cell/vision/caliper.hpp"

namespace {

// A belt at `belt` gray with noise, and a part spanning columns [x0, x1) over rows [40, 160):
// a bright body that fades to a rim of `rim` gray in its last `rim_px` columns.
cv::Mat scene(int x0, int x1, int rim_px, int belt, int rim, double noise, unsigned seed) {
  cv::Mat img(200, 320, CV_8UC1);
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, noise);
  for (int y = 0; y < img.rows; ++y) {
    for (int x = 0; x < img.cols; ++x) {
      double v = belt;
      if (y >= 40 && y < 160 && x >= x0 && x < x1) v = x >= x1 - rim_px ? rim : 150.0 - 0.5 * (x - x0);
      img.at<std::uint8_t>(y, x) = cv::saturate_cast<std::uint8_t>(v + n(rng));
    }
  }
  return img;
}

}  // namespace

TEST_CASE("caliper_finds_the_last_column_of_a_part_whose_rim_is_darker_than_the_belt") {
  for (unsigned seed = 1; seed <= 5; ++seed) {
    CAPTURE(seed);
    const cv::Mat img = scene(60, 200, 6, 48, 38, 2.0, seed);
    const auto x = cell::vision::last_part_column(img, cv::Rect(130, 30, 110, 140));
    REQUIRE(x);
    // The part's last column is 199.
    CHECK(*x == 199.0);
  }
}

TEST_CASE("caliper_does_not_take_belt_noise_or_a_speck_for_the_part") {
  cv::Mat img = scene(60, 200, 6, 48, 38, 2.0, 7);
  // A speck of two rows on the belt beyond the part.
  cv::rectangle(img, cv::Rect(215, 90, 3, 2), cv::Scalar(120), cv::FILLED);
  const auto x = cell::vision::last_part_column(img, cv::Rect(130, 30, 110, 140));
  REQUIRE(x);
  CHECK(*x == 199.0);
  // Belt only: no part.
  CHECK_FALSE(cell::vision::last_part_column(scene(0, 0, 0, 48, 38, 2.0, 8), cv::Rect(130, 30, 110, 140)));
}

TEST_CASE("caliper_stops_at_the_body_when_the_rim_is_lost_in_the_belt") {
  // A rim at the belt's level cannot be seen: the part ends where the body does.
  const cv::Mat img = scene(60, 200, 8, 48, 48, 2.0, 9);
  const auto x = cell::vision::last_part_column(img, cv::Rect(130, 30, 110, 140));
  REQUIRE(x);
  CHECK(*x == 191.0);
}

TEST_CASE("caliper_refuses_a_window_too_small_to_read_the_belt") {
  const cv::Mat img = scene(60, 200, 6, 48, 38, 2.0, 10);
  CHECK_FALSE(cell::vision::last_part_column(img, cv::Rect(195, 30, 6, 140)));
  CHECK_FALSE(cell::vision::last_part_column(img, cv::Rect(500, 30, 60, 140)));
}
