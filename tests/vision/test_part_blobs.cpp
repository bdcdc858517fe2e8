// From blobs to parts: the footprint against OpenCV's rotated rectangles swept over the angle
// range, fragment joining and border centres on parts drawn here and found by OpenCV's connected
// components (not by our detector or renderer).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "cell/vision/part_blobs.hpp"

using cell::vision::Blob;
using cell::vision::PartFootprint;
using cell::vision::PartSize;

namespace {

// The x extent of an along-by-across box turned by a, from OpenCV's corners.
double extent_by_corners(double along, double across, double a_deg) {
  cv::Point2f corners[4];
  cv::RotatedRect({0.f, 0.f}, cv::Size2f(static_cast<float>(along), static_cast<float>(across)),
                  static_cast<float>(a_deg))
      .points(corners);
  float lo = corners[0].x, hi = corners[0].x;
  for (const cv::Point2f& p : corners) lo = std::min(lo, p.x), hi = std::max(hi, p.x);
  return hi - lo;
}

// Every blob of a binary image, as OpenCV's connected components see it.
std::vector<Blob> components(const cv::Mat& mask) {
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8);
  std::vector<Blob> blobs;
  for (int i = 1; i < n; ++i) {
    Blob b;
    b.box_px = {stats.at<int>(i, cv::CC_STAT_LEFT), stats.at<int>(i, cv::CC_STAT_TOP),
                stats.at<int>(i, cv::CC_STAT_WIDTH), stats.at<int>(i, cv::CC_STAT_HEIGHT)};
    b.area_px = stats.at<int>(i, cv::CC_STAT_AREA);
    b.touches_edge = b.box_px.x == 0 || b.box_px.y == 0 || b.box_px.x + b.box_px.width == mask.cols ||
                     b.box_px.y + b.box_px.height == mask.rows;
    blobs.push_back(b);
  }
  return blobs;
}

// A filled part turned by a_deg about `centre`.
void draw_part(cv::Mat& mask, cv::Point2f centre, cv::Size2f size, float a_deg) {
  cv::Point2f corners[4];
  cv::RotatedRect(centre, size, a_deg).points(corners);
  std::vector<cv::Point> poly;
  for (const cv::Point2f& p : corners) poly.emplace_back(cvRound(p.x), cvRound(p.y));
  cv::fillConvexPoly(mask, poly, 255);
}

}  // namespace

TEST_CASE("widest_extent is the widest of OpenCV's rotated boxes over the angle range") {
  cv::RNG rng(20261217);
  for (int trial = 0; trial < 200; ++trial) {
    const double along = rng.uniform(5.0, 120.0), across = rng.uniform(5.0, 120.0);
    double lo = rng.uniform(-180.0, 180.0), hi = rng.uniform(-180.0, 180.0);
    if (lo > hi) std::swap(lo, hi);
    double swept = 0.0;
    constexpr int kSteps = 4000;
    for (int k = 0; k <= kSteps; ++k) swept = std::max(swept, extent_by_corners(along, across, lo + (hi - lo) * k / kSteps));
    CAPTURE(along);
    CAPTURE(across);
    CAPTURE(lo);
    CAPTURE(hi);
    const double ours = cell::vision::widest_extent(along, across, lo, hi);
    // The sweep can only miss the peak by what the extent moves in half a step, and OpenCV's corners are floats.
    const double step_rad = (hi - lo) / kSteps * CV_PI / 180.0;
    CHECK(ours >= swept - 1e-3);
    CHECK(ours <= swept + std::hypot(along, across) * step_rad + 1e-3);
  }
}

TEST_CASE("footprint_of a part of no size joins nothing") {
  PartSize none;
  const PartFootprint f = cell::vision::footprint_of(none);
  CHECK(f.area_px == 0.0);
  std::vector<Blob> pieces{{{0, 0, 5, 5}, 25, false}, {{6, 0, 5, 5}, 25, false}};
  cell::vision::join_fragments(pieces, f);
  CHECK(pieces.size() == 2);
}

TEST_CASE("a drawn part cut by bands across it is joined into one blob covering the part") {
  const PartSize size{80.0, 40.0, 4.0, -10.0, 10.0};
  const PartFootprint footprint = cell::vision::footprint_of(size);
  for (const float angle : {-8.f, 0.f, 5.f}) {
    for (const int bands : {1, 2}) {
      cv::Mat whole = cv::Mat::zeros(240, 320, CV_8UC1);
      draw_part(whole, {160.f, 120.f}, {80.f, 40.f}, angle);
      const cv::Rect part_box = cv::boundingRect(whole);
      cv::Mat cut = whole.clone();
      for (int b = 1; b <= bands; ++b) {
        const int x = part_box.x + part_box.width * b / (bands + 1);
        cut(cv::Rect(x - 3, 0, 6, cut.rows)).setTo(0);  // a stripe of the print that matches the belt
      }
      std::vector<Blob> pieces = components(cut);
      CAPTURE(angle);
      CAPTURE(bands);
      REQUIRE(pieces.size() == static_cast<std::size_t>(bands + 1));
      cell::vision::join_fragments(pieces, footprint);
      REQUIRE(pieces.size() == 1);
      CHECK(pieces[0].box_px == part_box);
      CHECK(pieces[0].area_px == cv::countNonZero(cut));
    }
  }
}

TEST_CASE("two whole parts side by side stay two, and a piece of a neighbour is not taken in") {
  const PartSize size{60.0, 30.0, 4.0, -5.0, 5.0};
  const PartFootprint footprint = cell::vision::footprint_of(size);
  cv::Mat mask = cv::Mat::zeros(200, 400, CV_8UC1);
  draw_part(mask, {100.f, 100.f}, {60.f, 30.f}, 0.f);
  draw_part(mask, {140.f, 100.f}, {12.f, 30.f}, 0.f);  // close behind it: together too long for one part
  draw_part(mask, {260.f, 100.f}, {60.f, 30.f}, 3.f);
  std::vector<Blob> pieces = components(mask);
  REQUIRE(pieces.size() == 3);
  const std::vector<Blob> before = pieces;
  cell::vision::join_fragments(pieces, footprint);
  REQUIRE(pieces.size() == 3);
  for (std::size_t i = 0; i < pieces.size(); ++i) CHECK(pieces[i].box_px == before[i].box_px);
}

TEST_CASE("centre_along places a part cut by the image border from the edge in view") {
  constexpr int kWidth = 320;
  constexpr int kLength = 61;  // odd: the drawn part's centre is a pixel centre
  for (int left = -50; left <= kWidth - 10; left += 7) {
    cv::Mat mask = cv::Mat::zeros(100, kWidth, CV_8UC1);
    const cv::Rect part(left, 30, kLength, 40);
    mask(part & cv::Rect(0, 0, kWidth, 100)).setTo(255);
    const std::vector<Blob> blobs = components(mask);
    REQUIRE(blobs.size() == 1);
    const cv::Rect& box = blobs[0].box_px;
    CAPTURE(left);
    const double true_centre = left + (kLength - 1) / 2.0;
    CHECK(cell::vision::centre_along(box.x, box.x + box.width, kWidth, kLength) == doctest::Approx(true_centre));
    // Not knowing the length, only the box's centre can be told, which is right for a whole part.
    const bool whole = left >= 0 && left + kLength <= kWidth;
    if (whole) CHECK(cell::vision::centre_along(box.x, box.x + box.width, kWidth, 0.0) == doctest::Approx(true_centre));
  }
}
