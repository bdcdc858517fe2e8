#include <doctest/doctest.h>

#include <opencv2/imgproc.hpp>

#include "cell/vision/detector.hpp"

using cell::vision::Detector;
using cell::vision::DetectorParams;

namespace {

cv::Mat textured_belt(int w, int h, std::uint64_t seed) {
  cv::Mat belt(h, w, CV_8UC1);
  cv::RNG rng(seed);
  rng.fill(belt, cv::RNG::NORMAL, 45, 4);
  return belt;
}

}  // namespace

TEST_CASE("adaptive threshold follows the seed's Thmin/Thmax/Dmin/Dmax mapping") {
  DetectorParams p;
  CHECK(cell::vision::adaptive_threshold(p, 10) == 5);
  CHECK(cell::vision::adaptive_threshold(p, 20) == 5);
  CHECK(cell::vision::adaptive_threshold(p, 128) == 20);
  CHECK(cell::vision::adaptive_threshold(p, 255) == 20);
  // Linear in between: half way from Dmin to Dmax gives half way from Thmin to Thmax.
  CHECK(cell::vision::adaptive_threshold(p, 74) == 13);
}

TEST_CASE("shake filter clears isolated pixels and keeps solid regions") {
  cv::Mat m = cv::Mat::zeros(10, 10, CV_8UC1);
  m.at<uchar>(1, 1) = 1;                      // isolated
  m.at<uchar>(8, 1) = 1, m.at<uchar>(8, 2) = 1;  // a pair: each has one neighbour
  m(cv::Rect(5, 5, 3, 3)).setTo(1);           // a solid block
  cv::Mat out;
  cell::vision::shake_filter(m, out);
  CHECK(out.at<uchar>(1, 1) == 0);
  CHECK(out.at<uchar>(8, 1) == 0);
  CHECK(cv::countNonZero(out(cv::Rect(5, 5, 3, 3))) == 9);
}

TEST_CASE("projection boxes separate objects that share columns or rows") {
  cv::Mat m = cv::Mat::zeros(100, 100, CV_8UC1);
  m(cv::Rect(10, 10, 20, 20)).setTo(1);
  m(cv::Rect(12, 60, 15, 25)).setTo(1);  // same columns as the first, other rows
  m(cv::Rect(60, 15, 30, 10)).setTo(1);  // same rows as the first, other columns
  m(cv::Rect(70, 70, 5, 5)).setTo(1);
  auto boxes = cell::vision::projection_boxes(m);
  REQUIRE(boxes.size() == 4);
  std::sort(boxes.begin(), boxes.end(), [](auto a, auto b) { return a.x * 1000 + a.y < b.x * 1000 + b.y; });
  CHECK(boxes[0] == cv::Rect(10, 10, 20, 20));
  CHECK(boxes[1] == cv::Rect(12, 60, 15, 25));
  CHECK(boxes[2] == cv::Rect(60, 15, 30, 10));
  CHECK(boxes[3] == cv::Rect(70, 70, 5, 5));
}

TEST_CASE("projection needs iteration for objects arranged so one pass cannot split them") {
  // Three blocks: A and B share rows, B and C share columns; a single column/row pass leaves A+B
  // in one row band; the iteration splits them.
  cv::Mat m = cv::Mat::zeros(60, 60, CV_8UC1);
  m(cv::Rect(5, 5, 10, 10)).setTo(1);    // A
  m(cv::Rect(30, 8, 10, 30)).setTo(1);   // B (tall)
  m(cv::Rect(8, 30, 10, 10)).setTo(1);   // C: columns overlap A, rows overlap B
  const auto boxes = cell::vision::projection_boxes(m);
  CHECK(boxes.size() == 3);
}

TEST_CASE("detector boxes a bright part on a textured belt and ignores the belt texture") {
  Detector det;
  cv::Mat empty = textured_belt(320, 240, 1);
  CHECK(det.detect(empty).empty());  // first frame initialises the background
  cv::Mat again = textured_belt(320, 240, 2);  // a new texture patch: must not trigger
  CHECK(det.detect(again).empty());
  cv::Mat with_part = textured_belt(320, 240, 3);
  cv::circle(with_part, {150, 100}, 30, cv::Scalar(200), cv::FILLED);
  const auto blobs = det.detect(with_part);
  REQUIRE(blobs.size() == 1);
  const cv::Rect b = blobs[0].box_px;
  CHECK(std::abs(b.x - 120) <= 2);
  CHECK(std::abs(b.y - 70) <= 2);
  CHECK(std::abs(b.width - 61) <= 4);
  CHECK(std::abs(b.height - 61) <= 4);
  CHECK_FALSE(blobs[0].touches_edge);
}

TEST_CASE("detector flags a part cut by the image border") {
  Detector det;
  det.detect(textured_belt(320, 240, 4));
  cv::Mat f = textured_belt(320, 240, 5);
  cv::rectangle(f, cv::Rect(0, 50, 40, 40), cv::Scalar(220), cv::FILLED);
  const auto blobs = det.detect(f);
  REQUIRE(blobs.size() == 1);
  CHECK(blobs[0].touches_edge);
}

TEST_CASE("detector background follows slow lighting drift") {
  Detector det;
  cv::Mat belt = textured_belt(320, 240, 6);
  det.detect(belt);
  // 30 % brighter over 200 frames, with no part: nothing may be detected on the way.
  int false_blobs = 0;
  for (int i = 1; i <= 200; ++i) {
    cv::Mat f;
    belt.convertTo(f, CV_8U, 1.0 + 0.3 * i / 200.0);
    false_blobs += static_cast<int>(det.detect(f).size());
  }
  CHECK(false_blobs == 0);
}

TEST_CASE("previous-frame reference (seed 000) sees only what moved") {
  DetectorParams p;
  p.reference = cell::vision::DifferenceReference::previous_frame;
  Detector det(p);
  cv::Mat f = cv::Mat(240, 320, CV_8UC1, cv::Scalar(40));
  cv::rectangle(f, cv::Rect(100, 100, 40, 40), cv::Scalar(200), cv::FILLED);
  det.detect(f);
  CHECK(det.detect(f).empty());  // standing still: no difference
  cv::Mat g = cv::Mat(240, 320, CV_8UC1, cv::Scalar(40));
  cv::rectangle(g, cv::Rect(110, 100, 40, 40), cv::Scalar(200), cv::FILLED);
  CHECK_FALSE(det.detect(g).empty());
}
