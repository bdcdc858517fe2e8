#include <doctest/doctest.h>

#include <algorithm>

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

TEST_CASE("against the belt's level, a view the background never saw shows its parts, and the background is kept") {
  Detector det;
  det.detect(textured_belt(320, 240, 11));  // the home view's background
  // Another stretch of belt, 30 % brighter, with two parts and a third cut by the border: the
  // background does not apply, the frame's own belt level does.
  cv::Mat away;
  textured_belt(320, 240, 12).convertTo(away, CV_8U, 1.3);
  cv::circle(away, {90, 120}, 25, cv::Scalar(200), cv::FILLED);
  cv::rectangle(away, cv::Rect(180, 60, 50, 30), cv::Scalar(170), cv::FILLED);
  cv::rectangle(away, cv::Rect(290, 150, 30, 30), cv::Scalar(210), cv::FILLED);
  auto blobs = det.detect_against_belt_level(away);
  REQUIRE(blobs.size() == 3);
  std::sort(blobs.begin(), blobs.end(), [](const auto& a, const auto& b) { return a.box_px.x < b.box_px.x; });
  const cv::Rect drawn[] = {{65, 95, 51, 51}, {180, 60, 50, 30}, {290, 150, 30, 30}};
  for (int i = 0; i < 3; ++i) {
    INFO("part " << i);
    const cv::Rect b = blobs[static_cast<std::size_t>(i)].box_px;
    CHECK(std::abs(b.x - drawn[i].x) <= 2);
    CHECK(std::abs(b.y - drawn[i].y) <= 2);
    CHECK(std::abs(b.x + b.width - drawn[i].x - drawn[i].width) <= 2);
    CHECK(std::abs(b.y + b.height - drawn[i].y - drawn[i].height) <= 2);
    CHECK(blobs[static_cast<std::size_t>(i)].touches_edge == (i == 2));
  }
  CHECK(det.detect_against_belt_level(textured_belt(320, 240, 13)).empty());  // bare belt: nothing
  // Home again: the background learnt there still holds (a fresh patch of the same belt is empty).
  CHECK(det.detect(textured_belt(320, 240, 14)).empty());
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

// ---- The fused passes against the OpenCV composition they replace ----

namespace {

cv::Mat random_mask01(cv::Size size, double density, std::uint64_t seed) {
  cv::Mat u(size, CV_32F);
  cv::RNG rng(seed);
  rng.fill(u, cv::RNG::UNIFORM, 0.0, 1.0);
  cv::Mat m = u < density;
  return m / 255;
}

// The shake filter as OpenCV composes it: the 3x3 ring's sum, compared, and-ed with the mask.
cv::Mat opencv_shake(const cv::Mat& mask01) {
  cv::Mat neighbours;
  const cv::Mat ring = (cv::Mat_<float>(3, 3) << 1, 1, 1, 1, 0, 1, 1, 1, 1);
  cv::filter2D(mask01, neighbours, CV_8U, ring, cv::Point(-1, -1), 0, cv::BORDER_CONSTANT);
  return mask01 & (neighbours >= 2) / 255;
}

// The detector as OpenCV calls compose it, one image per step (its first implementation).
struct OpenCvDetector {
  DetectorParams p;
  cv::Mat reference, occupied;

  std::vector<cv::Rect> detect(const cv::Mat& frame, cv::Mat& mask) {
    cv::Mat small, small_f;
    cv::resize(frame, small, cv::Size(frame.cols / 2, frame.rows / 2), 0, 0, cv::INTER_AREA);
    small.convertTo(small_f, CV_32F);
    if (reference.empty()) {
      reference = small_f.clone();
      mask = cv::Mat::zeros(small.size(), CV_8UC1);
      return {};
    }
    double max_gray = 0;
    cv::minMaxLoc(small, nullptr, &max_gray);
    const int th = cell::vision::adaptive_threshold(p, static_cast<int>(max_gray));
    cv::Mat diff;
    cv::absdiff(small_f, reference, diff);
    cv::Mat raw = diff > th;
    raw /= 255;
    const int k = 2 * p.close_px + 1;
    cv::morphologyEx(opencv_shake(raw), mask, cv::MORPH_CLOSE, cv::getStructuringElement(cv::MORPH_RECT, {k, k}));
    cv::Mat labels, stats, centroids;
    const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
    for (int i = 1; i < n; ++i)
      if (stats.at<int>(i, cv::CC_STAT_AREA) < p.min_component_px) mask.setTo(0, labels == i);
    const auto boxes = cell::vision::projection_boxes(mask, p.max_projection_depth, p.merge_gap_px);
    occupied = cv::Mat::zeros(mask.size(), CV_8UC1);
    for (const cv::Rect& b : boxes)
      occupied(cv::Rect(b.x - 2, b.y - 2, b.width + 4, b.height + 4) & cv::Rect({}, mask.size())).setTo(1);
    const cv::Mat free_belt = occupied == 0;
    if (cv::countNonZero(free_belt) >= static_cast<int>(free_belt.total() / 50)) {
      const double now = cv::mean(small_f, free_belt)[0], before = cv::mean(reference, free_belt)[0];
      if (before > 1.0) reference *= std::clamp(now / before, 1.0 - p.max_lighting_step, 1.0 + p.max_lighting_step);
    }
    cv::Mat blended;
    cv::addWeighted(reference, 1.0 - p.background_rate, small_f, p.background_rate, 0.0, blended);
    blended.copyTo(reference, free_belt);
    const double slow = p.background_rate * 0.02;
    cv::addWeighted(reference, 1.0 - slow, small_f, slow, 0.0, blended);
    blended.copyTo(reference, occupied);
    std::vector<cv::Rect> kept;
    for (const cv::Rect& b : boxes)
      if (b.area() >= p.min_area_px) kept.push_back(b);
    return kept;
  }
};

// A belt drawn here (not by the simulator): grain, light drifting by a third, bright discs and dark
// squares travelling at different speeds, dust specks.
cv::Mat drawn_frame(int i) {
  cv::Mat f = textured_belt(320, 240, 100 + static_cast<std::uint64_t>(i));
  f.convertTo(f, CV_8U, 1.0 + 0.33 * std::sin(i * 0.05));
  cv::circle(f, {(i * 7) % 360 - 20, 80}, 25, cv::Scalar(210), cv::FILLED);
  cv::rectangle(f, cv::Rect((i * 11) % 380 - 30, 150, 36, 30), cv::Scalar(8), cv::FILLED);
  cv::RNG rng(static_cast<std::uint64_t>(i));
  for (int d = 0; d < 6; ++d) f.at<uchar>(rng.uniform(0, 240), rng.uniform(0, 320)) = 255;
  return f;
}

}  // namespace

TEST_CASE("the shake filter is the 3x3 ring's count, on masks of every density and odd sizes") {
  for (const cv::Size size : {cv::Size(1, 1), cv::Size(1, 9), cv::Size(9, 1), cv::Size(2, 2), cv::Size(37, 23), cv::Size(320, 240)})
    for (const double density : {0.0, 0.05, 0.2, 0.5, 0.9, 1.0}) {
      CAPTURE(size);
      CAPTURE(density);
      const cv::Mat m = random_mask01(size, density, static_cast<std::uint64_t>(size.area() * 100 + density * 10));
      cv::Mat out;
      cell::vision::shake_filter(m, out);
      CHECK(cv::norm(out, opencv_shake(m), cv::NORM_INF) == 0);
    }
}

// Dust removal as OpenCV labels it: every 8-connected group with fewer than min_px pixels cleared.
cv::Mat opencv_drop_small(const cv::Mat& mask01, int min_px) {
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(mask01, labels, stats, centroids, 8, CV_32S);
  cv::Mat out = mask01.clone();
  for (int i = 1; i < n; ++i)
    if (stats.at<int>(i, cv::CC_STAT_AREA) < min_px) out.setTo(0, labels == i);
  return out;
}

TEST_CASE("dust removal clears the groups OpenCV's labelling finds too small, on masks of every density") {
  cell::vision::detail::ComponentScratch scratch;  // one scratch for every case: nothing leaks across
  std::size_t cleared_px = 0, kept_px = 0;
  for (const cv::Size size : {cv::Size(1, 1), cv::Size(1, 9), cv::Size(9, 1), cv::Size(7, 3), cv::Size(37, 23), cv::Size(320, 240)})
    for (const double density : {0.0, 0.05, 0.3, 0.45, 0.6, 1.0})
      for (const int min_px : {1, 2, 5, 24, 400}) {
        CAPTURE(size);
        CAPTURE(density);
        CAPTURE(min_px);
        const cv::Mat m = random_mask01(size, density, static_cast<std::uint64_t>(size.area() * 7 + density * 100 + min_px));
        cv::Mat ours = m.clone();
        cell::vision::detail::drop_small_components(ours, min_px, scratch);
        const cv::Mat theirs = opencv_drop_small(m, min_px);
        REQUIRE(cv::norm(ours, theirs, cv::NORM_INF) == 0);
        kept_px += static_cast<std::size_t>(cv::countNonZero(ours));
        cleared_px += static_cast<std::size_t>(cv::countNonZero(m) - cv::countNonZero(ours));
      }
  // Shapes that join only at a corner, or through a long snake: one group each.
  cv::Mat corner = cv::Mat::zeros(6, 6, CV_8UC1);
  for (int i = 0; i < 6; ++i) corner.at<uchar>(i, i) = 1;
  cv::Mat snake = cv::Mat::zeros(20, 20, CV_8UC1);
  for (int y = 0; y < 20; y += 2) snake.row(y).colRange(1, 19).setTo(1), snake.at<uchar>(y + 1, (y / 2) % 2 ? 1 : 18) = 1;
  for (const cv::Mat& m : {corner, snake})
    for (const int min_px : {2, 6, 7, 200}) {
      cv::Mat ours = m.clone();
      cell::vision::detail::drop_small_components(ours, min_px, scratch);
      CHECK(cv::norm(ours, opencv_drop_small(m, min_px), cv::NORM_INF) == 0);
    }
  CHECK(cleared_px > 1000);  // the cases cleared something and kept something
  CHECK(kept_px > 1000);
}

TEST_CASE("the closing is OpenCV's square closing, on masks of every density, odd sizes and radii") {
  cell::vision::detail::CloseScratch scratch;  // one scratch for every case, as the detector keeps it
  std::size_t filled_px = 0;
  for (const cv::Size size : {cv::Size(1, 1), cv::Size(1, 9), cv::Size(9, 1), cv::Size(3, 2), cv::Size(37, 23), cv::Size(320, 240)})
    for (const double density : {0.0, 0.05, 0.2, 0.5, 1.0})
      for (const int radius : {0, 1, 2, 3, 6}) {
        CAPTURE(size);
        CAPTURE(density);
        CAPTURE(radius);
        const cv::Mat m = random_mask01(size, density, static_cast<std::uint64_t>(size.area() * 13 + density * 100 + radius));
        cv::Mat ours, theirs;
        cell::vision::detail::close_square(m, radius, scratch, ours);
        const int k = 2 * radius + 1;
        cv::morphologyEx(m, theirs, cv::MORPH_CLOSE, cv::getStructuringElement(cv::MORPH_RECT, {k, k}));
        REQUIRE(cv::norm(ours, theirs, cv::NORM_INF) == 0);
        filled_px += static_cast<std::size_t>(cv::countNonZero(ours) - cv::countNonZero(m));
      }
  // A belt's mask: mostly empty rows, parts and specks separated by gaps of one to six rows, some at
  // the borders (the closing skips empty rows; it must not skip a gap it fills).
  cv::Mat belt = cv::Mat::zeros(240, 320, CV_8UC1);
  int y = 0;
  for (int gap = 1; y < 240; gap = gap % 6 + 1) {
    belt(cv::Rect((y * 37) % 300, y, 3 + y % 17, 1 + y % 4) & cv::Rect(0, 0, 320, 240)).setTo(1);
    y += 1 + y % 4 + gap;
  }
  belt.row(239).colRange(100, 140).setTo(1);
  for (const int radius : {1, 2, 3}) {
    CAPTURE(radius);
    cv::Mat ours, theirs;
    cell::vision::detail::close_square(belt, radius, scratch, ours);
    const int k = 2 * radius + 1;
    cv::morphologyEx(belt, theirs, cv::MORPH_CLOSE, cv::getStructuringElement(cv::MORPH_RECT, {k, k}));
    CHECK(cv::norm(ours, theirs, cv::NORM_INF) == 0);
    filled_px += static_cast<std::size_t>(cv::countNonZero(ours) - cv::countNonZero(belt));
  }
  CHECK(filled_px > 1000);  // the closings filled gaps: the cases are not all trivial
}

// The iterative projection with OpenCV's projections: cv::reduce's column and row sums.
void opencv_split(const cv::Mat& mask01, cv::Rect r, int depth, int max_depth, int merge_gap, std::vector<cv::Rect>& out) {
  const auto runs = [merge_gap](const cv::Mat& sums) {
    std::vector<std::pair<int, int>> found;
    for (int i = 0; i < static_cast<int>(sums.total()); ++i) {
      if (sums.ptr<int>()[i] == 0) continue;
      if (!found.empty() && i - found.back().second < std::max(merge_gap, 1)) {  // touching, or a gap too thin
        found.back().second = i + 1;
      } else {
        found.emplace_back(i, i + 1);
      }
    }
    return found;
  };
  cv::Mat columns, rows;
  cv::reduce(mask01(r), columns, 0, cv::REDUCE_SUM, CV_32S);
  std::vector<cv::Rect> pieces;
  for (const auto& [c0, c1] : runs(columns)) {
    const cv::Rect band(r.x + c0, r.y, c1 - c0, r.height);
    cv::reduce(mask01(band), rows, 1, cv::REDUCE_SUM, CV_32S);
    for (const auto& [w0, w1] : runs(rows)) pieces.emplace_back(band.x, band.y + w0, band.width, w1 - w0);
  }
  if ((pieces.size() == 1 && pieces[0] == r) || depth >= max_depth) {
    out.insert(out.end(), pieces.begin(), pieces.end());
    return;
  }
  for (const cv::Rect& piece : pieces) opencv_split(mask01, piece, depth + 1, max_depth, merge_gap, out);
}

TEST_CASE("the projection's boxes are those of OpenCV's column and row sums, on masks of scattered shapes") {
  std::size_t boxes_seen = 0;
  for (int seed = 0; seed < 60; ++seed) {
    CAPTURE(seed);
    cv::Mat m = cv::Mat::zeros(120 + seed % 7, 160 + seed % 5, CV_8UC1);
    cv::RNG rng(static_cast<std::uint64_t>(seed));
    for (int k = 0; k < 1 + seed % 9; ++k)
      cv::ellipse(m, {rng.uniform(0, m.cols), rng.uniform(0, m.rows)}, {rng.uniform(1, 25), rng.uniform(1, 25)},
                  rng.uniform(0.0, 180.0), 0, 360, cv::Scalar(1), seed % 3 == 0 ? 1 : cv::FILLED);
    for (const int merge_gap : {1, 4}) {
      std::vector<cv::Rect> theirs;
      opencv_split(m, cv::Rect(0, 0, m.cols, m.rows), 0, 16, merge_gap, theirs);
      const auto ours = cell::vision::projection_boxes(m, 16, merge_gap);
      REQUIRE(ours == theirs);
      boxes_seen += ours.size();
    }
  }
  CHECK(boxes_seen > 300);
}

TEST_CASE("the difference mask is absdiff then compare, at every threshold") {
  cv::Mat small(240, 320, CV_8UC1), reference(240, 320, CV_32F);
  cv::RNG rng(7);
  rng.fill(small, cv::RNG::UNIFORM, 0, 256);
  rng.fill(reference, cv::RNG::UNIFORM, -5.0, 260.0);
  reference.at<float>(3, 3) = static_cast<float>(small.at<uchar>(3, 3)) + 12.0f;  // exactly at threshold 12
  for (const int th : {0, 5, 12, 20, 255}) {
    CAPTURE(th);
    cv::Mat small_f, diff, ours;
    small.convertTo(small_f, CV_32F);
    cv::absdiff(small_f, reference, diff);
    const cv::Mat theirs = (diff > th) / 255;
    cell::vision::detail::difference_mask(small, reference, th, ours);
    CHECK(cv::norm(ours, theirs, cv::NORM_INF) == 0);
  }
}

TEST_CASE("the detector finds the same boxes as the OpenCV composition over a drawn belt with drifting light") {
  Detector ours;
  OpenCvDetector theirs;
  std::size_t boxes_seen = 0, mask_px = 0, mask_px_differing = 0;
  for (int i = 0; i < 120; ++i) {
    CAPTURE(i);
    const cv::Mat frame = drawn_frame(i);
    const auto blobs = ours.detect(frame);
    cv::Mat their_mask;
    const auto their_boxes = theirs.detect(frame, their_mask);
    REQUIRE(blobs.size() == their_boxes.size());
    for (std::size_t b = 0; b < blobs.size(); ++b) {
      const cv::Rect& r = their_boxes[b];
      CHECK(blobs[b].box_px == cv::Rect(r.x * 2, r.y * 2, r.width * 2, r.height * 2));
    }
    boxes_seen += blobs.size();
    cv::Mat differing;
    cv::compare(ours.last_mask(), their_mask, differing, cv::CMP_NE);
    mask_px += their_mask.total();
    mask_px_differing += static_cast<std::size_t>(cv::countNonZero(differing));
  }
  CHECK(boxes_seen > 150);  // both parts, most frames
  // The background blends in float with its own rounding; a pixel at the threshold may differ.
  CHECK(mask_px_differing * 10000 <= mask_px);
  MESSAGE("boxes ", boxes_seen, ", mask pixels differing ", mask_px_differing, " of ", mask_px);
}
