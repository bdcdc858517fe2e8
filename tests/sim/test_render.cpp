// The simulated camera's renderer: reproducibility, belt motion, subpixel placement, defects of the
// stated size in the stated place, and the optics.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "cell/sim/render.hpp"

using namespace cell::sim;

namespace {

constexpr double kPpm = 3.0;

bool identical(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0.0;
}

cv::Mat premultiplied(const Sprite& s) {
  cv::Mat g, a, p;
  s.gray.convertTo(g, CV_32F);
  s.alpha.convertTo(a, CV_32F, 1.0 / 255.0);
  cv::multiply(g, a, p);
  return p;
}

cv::Mat alpha_f(const Sprite& s) {
  cv::Mat a;
  s.alpha.convertTo(a, CV_32F, 1.0 / 255.0);
  return a;
}

Optics clean_optics() {
  Optics o;
  o.noise_sigma = 0.0;
  return o;
}

cv::Mat compose(const BeltTexture& belt, double offset, const std::vector<PlacedSprite>& parts,
                const Optics& optics, cv::Size size = {640, 480}) {
  cv::Mat frame(size, CV_8UC1);
  compose_frame(belt, offset, parts, optics, frame);
  return frame;
}

// Intensity centroid of frame - background, over the whole frame.
cv::Point2d centroid_of_difference(const cv::Mat& frame, const cv::Mat& background) {
  cv::Mat f, b, d;
  frame.convertTo(f, CV_64F);
  background.convertTo(b, CV_64F);
  d = f - b;
  const cv::Moments m = cv::moments(d, false);
  return {m.m10 / m.m00, m.m01 / m.m00};
}

struct Pair {
  Sprite good, bad;
};

Pair render_pair(Product p, Defect d, double angle, std::uint64_t seed, double ppm = kPpm) {
  return {render_part({p, Defect::none, angle, seed}, ppm), render_part({p, d, angle, seed}, ppm)};
}

// Pixels where the defect visibly changed the part (premultiplied gray or coverage).
cv::Mat changed_mask(const Pair& pr, double threshold = 6.0) {
  cv::Mat dp, da, m1, m2, mask;
  cv::absdiff(premultiplied(pr.good), premultiplied(pr.bad), dp);
  cv::absdiff(alpha_f(pr.good), alpha_f(pr.bad), da);
  cv::compare(dp, threshold, m1, cv::CMP_GT);
  cv::compare(da, threshold / 255.0, m2, cv::CMP_GT);
  cv::bitwise_or(m1, m2, mask);
  return mask;
}

int count_outside(const cv::Mat& mask, const cv::Rect& box) {
  cv::Mat outside = mask.clone();
  outside(box & cv::Rect(0, 0, mask.cols, mask.rows)).setTo(0);
  return cv::countNonZero(outside);
}

// Part area lost to the defect, in mm^2, optionally only within radius_px of the sprite centre.
double removed_area_mm2(const Pair& pr, double ppm, double max_radius_px = 1e9) {
  cv::Mat d = alpha_f(pr.good) - alpha_f(pr.bad);
  double sum = 0.0;
  for (int y = 0; y < d.rows; ++y) {
    for (int x = 0; x < d.cols; ++x) {
      if (std::hypot(x - pr.good.center_px.x, y - pr.good.center_px.y) < max_radius_px) {
        sum += d.at<float>(y, x);
      }
    }
  }
  return sum / (ppm * ppm);
}

double masked_ncc(const Sprite& a, const Sprite& b) {
  cv::Mat fa, fb;
  a.gray.convertTo(fa, CV_64F);
  b.gray.convertTo(fb, CV_64F);
  const cv::Mat mask = (a.alpha == 255) & (b.alpha == 255);
  cv::Scalar ma, sa, mb, sb;
  cv::meanStdDev(fa, ma, sa, mask);
  cv::meanStdDev(fb, mb, sb, mask);
  cv::Mat prod;
  cv::multiply(fa - ma[0], fb - mb[0], prod);
  return cv::mean(prod, mask)[0] / (sa[0] * sb[0]);
}

const std::vector<Defect> kGearDefects = {Defect::gear_missing_tooth, Defect::gear_notch,
                                          Defect::gear_crack, Defect::gear_short_shot};
const std::vector<Defect> kCanDefects = {Defect::can_dent, Defect::can_torn_label,
                                         Defect::can_missing_label, Defect::can_wrong_label};

}  // namespace

TEST_CASE("names_and_nominal_sizes_are_as_documented") {
  CHECK(std::string(to_string(Product::gear)) == "gear");
  CHECK(std::string(to_string(Product::can)) == "can");
  CHECK(std::string(to_string(Defect::none)) == "none");
  CHECK(std::string(to_string(Defect::gear_notch)) == "gear_notch");
  CHECK(std::string(to_string(Defect::can_wrong_label)) == "can_wrong_label");
  CHECK(nominal_size(Product::gear).along_mm == 20.0);
  CHECK(nominal_size(Product::can).along_mm == 66.0);
  CHECK(nominal_size(Product::can).across_mm == 115.0);
  CHECK(defect_applies(Product::gear, Defect::gear_crack));
  CHECK_FALSE(defect_applies(Product::gear, Defect::can_dent));
  CHECK_THROWS_AS(render_part({Product::gear, Defect::can_dent, 0.0, 1}, kPpm),
                  std::invalid_argument);
  CHECK_THROWS_AS(render_part({Product::can, Defect::none, 0.0, 1}, 0.0), std::invalid_argument);
  CHECK_THROWS_AS(render_part({Product::can, Defect::none, 0.0, 1}, kMaxPxPerMm * 1.01),
                  std::invalid_argument);
}

TEST_CASE("same_look_renders_bit_identical_sprites") {
  std::vector<PartLook> looks = {{Product::gear, Defect::none, 12.5, 3},
                                 {Product::can, Defect::none, -1.5, 3}};
  for (Defect d : kGearDefects) looks.push_back({Product::gear, d, 33.0, 9});
  for (Defect d : {Defect::can_torn_label, Defect::can_wrong_label})
    looks.push_back({Product::can, d, 2.0, 9});
  for (const auto& look : looks) {
    CAPTURE(std::string(to_string(look.defect)));
    const Sprite a = render_part(look, kPpm);
    const Sprite b = render_part(look, kPpm);
    CHECK(identical(a.gray, b.gray));
    CHECK(identical(a.alpha, b.alpha));
    CHECK(a.defect_box_px == b.defect_box_px);
    CHECK(a.center_px == b.center_px);
    CHECK(a.gray.type() == CV_8UC1);
    CHECK(a.alpha.type() == CV_8UC1);
    CHECK(a.defect_box_px.empty() == (look.defect == Defect::none));
  }
}

TEST_CASE("the_seed_moves_the_defect") {
  for (Defect d : {Defect::gear_notch, Defect::can_dent, Defect::can_torn_label}) {
    const Product p = defect_applies(Product::gear, d) ? Product::gear : Product::can;
    int distinct = 0;
    const cv::Rect first = render_part({p, d, 0.0, 1}, kPpm).defect_box_px;
    for (std::uint64_t seed = 2; seed < 4; ++seed) {
      distinct += render_part({p, d, 0.0, seed}, kPpm).defect_box_px != first ? 1 : 0;
    }
    CAPTURE(std::string(to_string(d)));
    CHECK(distinct == 2);
  }
}

TEST_CASE("sprite_extent_matches_the_nominal_size") {
  for (Product p : {Product::gear, Product::can}) {
    const Sprite s = render_part({p, Defect::none, 0.0, 1}, kPpm);
    const cv::Rect bb = cv::boundingRect(s.alpha > 127);
    CAPTURE(std::string(to_string(p)));
    CHECK(bb.width / kPpm == doctest::Approx(nominal_size(p).along_mm).epsilon(0.03));
    CHECK(bb.height / kPpm == doctest::Approx(nominal_size(p).across_mm).epsilon(0.03));
    const cv::Mat ring = s.alpha.clone();
    ring(cv::Rect(1, 1, ring.cols - 2, ring.rows - 2)).setTo(0);
    CHECK(cv::countNonZero(ring) == 0);  // the outer ring is transparent
  }
}

TEST_CASE("gear_has_a_bore_the_belt_shows_through_and_bright_plastic") {
  const Sprite s = render_part({Product::gear, Defect::none, 0.0, 1}, kPpm);
  const cv::Point c(static_cast<int>(s.center_px.x), static_cast<int>(s.center_px.y));
  CHECK(s.alpha.at<std::uint8_t>(c) == 0);
  const int r_px = static_cast<int>(2.0 * kPpm);  // inside the 5 mm bore
  CHECK(s.alpha.at<std::uint8_t>(c + cv::Point(r_px, 0)) == 0);
  const double plastic = cv::mean(s.gray, s.alpha == 255)[0];
  CHECK(plastic > 180.0);
  CHECK(plastic < 215.0);
}

TEST_CASE("compose_is_deterministic_and_the_noise_seed_matters") {
  const BeltTexture belt(5, kPpm, 480);
  const Sprite g = render_part({Product::gear, Defect::none, 10.0, 1}, kPpm);
  const std::vector<PlacedSprite> parts = {{&g, {300.3, 200.7}}};
  Optics o;
  o.noise_seed = 42;
  o.motion_blur_px = 3.5;
  const cv::Mat a = compose(belt, 17.25, parts, o);
  CHECK(identical(a, compose(belt, 17.25, parts, o)));
  o.noise_seed = 43;
  CHECK_FALSE(identical(a, compose(belt, 17.25, parts, o)));
  CHECK(identical(a, compose(BeltTexture(5, kPpm, 480), 17.25, parts, Optics{1.0, 2.0, 3.5, 42})));
}

TEST_CASE("belt_texture_moves_with_the_belt") {
  const BeltTexture belt(11, kPpm, 64);
  cv::Mat base;
  belt.render(10.3, 640, base);
  for (int d : {1, 7, 100, 4096 + 5, -33}) {
    cv::Mat moved;
    belt.render(10.3 + d, 640, moved);
    CAPTURE(d);
    const int w = 640 - std::abs(d % 4096) - 1;
    const int x_base = d > 0 ? 0 : -d;
    const int x_moved = d > 0 ? d % 4096 : 0;
    // moved(x + d) == base(x): the pattern travelled d pixels to the right.
    CHECK(identical(moved(cv::Rect(x_moved, 0, w, 64)), base(cv::Rect(x_base, 0, w, 64))));
  }
  cv::Mat wrapped;
  belt.render(10.3 + 3 * 4096, 640, wrapped);
  CHECK(identical(wrapped, base));
  // Half a pixel of travel lies between the neighbouring whole-pixel positions.
  cv::Mat a, b, h;
  belt.render_levels(10.0, 640, 64, a);
  belt.render_levels(11.0, 640, 64, b);
  belt.render_levels(10.5, 640, 64, h);
  cv::Mat mid = 0.5 * (a + b);
  CHECK(cv::norm(h, mid, cv::NORM_INF) < 1e-3);
}

TEST_CASE("belt_texture_is_dark_rubber_within_12_levels_of_its_local_mean_after_2x2") {
  for (std::uint64_t seed : {1u, 2u}) {
    const BeltTexture belt(seed, kPpm, 480);
    cv::Mat t, f, binned, local, dev;
    belt.render(0.0, belt.period_px(), t);
    t.convertTo(f, CV_32F);
    cv::resize(f, binned, cv::Size(f.cols / 2, f.rows / 2), 0, 0, cv::INTER_AREA);
    cv::blur(binned, local, cv::Size(17, 17), cv::Point(-1, -1), cv::BORDER_REFLECT);
    dev = binned - local;
    double lo = 0, hi = 0;
    cv::minMaxLoc(dev, &lo, &hi);
    cv::Scalar mean, sd;
    cv::meanStdDev(binned, mean, sd);
    CAPTURE(seed);
    CHECK(mean[0] == doctest::Approx(45.0).epsilon(0.06));
    CHECK(lo >= -12.0);
    CHECK(hi <= 12.0);
    CHECK(sd[0] > 1.5);  // a texture, not a flat colour
  }
}

TEST_CASE("part_centroid_follows_subpixel_placement_within_0_05_px") {
  // The part rides on the belt: the belt moves by the part's x shift too, so the frame minus the
  // empty belt is the part's own contribution, moved. Sensor noise (the same seed in both frames,
  // so it cancels) dithers the 8-bit rounding: without it, rounding a smooth shading gradient is
  // correlated with the gradient's sign and biases a centroid by up to 0.1 px.
  const BeltTexture belt(3, kPpm, 480);
  Optics o;
  o.noise_sigma = 2.0;
  o.noise_seed = 77;
  for (Product p : {Product::gear, Product::can}) {
    const Sprite s = render_part({p, Defect::none, 7.0, 2}, kPpm);
    const cv::Point2d c0(320.0, 240.0);
    const cv::Point2d ref =
        centroid_of_difference(compose(belt, 0.0, {{&s, c0}}, o), compose(belt, 0.0, {}, o));
    for (const cv::Point2d shift : {cv::Point2d(0.25, 0.0), cv::Point2d(0.5, 0.75),
                                    cv::Point2d(-0.37, 0.11), cv::Point2d(3.6, -2.2)}) {
      const cv::Point2d c = centroid_of_difference(compose(belt, shift.x, {{&s, c0 + shift}}, o),
                                                   compose(belt, shift.x, {}, o));
      CAPTURE(std::string(to_string(p)));
      CAPTURE(shift);
      CHECK(std::abs(c.x - ref.x - shift.x) < 0.05);
      CHECK(std::abs(c.y - ref.y - shift.y) < 0.05);
    }
  }
}

TEST_CASE("a_part_partly_outside_the_frame_is_clipped") {
  const BeltTexture belt(3, kPpm, 200);
  const Sprite g = render_part({Product::gear, Defect::gear_notch, 20.0, 4}, kPpm);
  const Optics o = clean_optics();
  const cv::Size size(200, 200);
  // Frame b sees the same belt and part 100 px further right, fully inside.
  for (const cv::Point2d at : {cv::Point2d(5.25, 100.5), cv::Point2d(-25.5, 3.0)}) {
    const cv::Mat a = compose(belt, 0.0, {{&g, at}}, o, size);
    const cv::Mat b = compose(belt, 100.0, {{&g, at + cv::Point2d(100.0, 0.0)}}, o, size);
    CHECK(identical(a(cv::Rect(0, 0, 100, 200)), b(cv::Rect(100, 0, 100, 200))));
  }
  const cv::Mat far = compose(belt, 0.0, {{&g, {-500.0, 90.0}}}, o, size);
  CHECK(identical(far, compose(belt, 0.0, {}, o, size)));
}

TEST_CASE("each_defect_changes_the_part_inside_its_box_and_nowhere_else") {
  const auto check = [](const Sprite& good, Product p, Defect d, double angle, std::uint64_t seed) {
    const Pair pr{good, render_part({p, d, angle, seed}, kPpm)};
    const cv::Mat mask = changed_mask(pr);
    const cv::Rect box = pr.bad.defect_box_px;
    CAPTURE(std::string(to_string(d)));
    CAPTURE(seed);
    REQUIRE_FALSE(box.empty());
    CHECK((box & cv::Rect(0, 0, mask.cols, mask.rows)) == box);
    CHECK(cv::countNonZero(mask(box)) >= 6);
    CHECK(count_outside(mask, box) <= 2);
  };
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    const double angle = 11.0 * static_cast<double>(seed);
    const Sprite good = render_part({Product::gear, Defect::none, angle, seed}, kPpm);
    for (Defect d : kGearDefects) check(good, Product::gear, d, angle, seed);
  }
  for (std::uint64_t seed = 1; seed <= 2; ++seed) {
    const double angle = seed == 1 ? 2.5 : -3.0;
    const Sprite good = render_part({Product::can, Defect::none, angle, seed}, kPpm);
    for (Defect d : kCanDefects) check(good, Product::can, d, angle, seed);
  }
}

TEST_CASE("gear_notch_removes_3_by_2_mm_of_rim") {
  for (double ppm : {3.0, 6.0}) {
    for (std::uint64_t seed = 1; seed <= 3; ++seed) {
      const Pair pr = render_pair(Product::gear, Defect::gear_notch, 5.0, seed, ppm);
      // Below the tooth roots (r < 7.75 mm) the bite is a 3 x 2 mm rectangle (6.3 mm^2 with the
      // root circle's curvature); the tooth material above it goes too.
      const double rim = removed_area_mm2(pr, ppm, 7.75 * ppm);
      const double total = removed_area_mm2(pr, ppm);
      CAPTURE(ppm);
      CAPTURE(seed);
      CHECK(rim == doctest::Approx(6.3).epsilon(0.12));
      CHECK(total > rim + 1.0);
      CHECK(total < rim + 4.5);
      const cv::Rect box = pr.bad.defect_box_px;
      const double diag_mm = std::hypot(box.width, box.height) / ppm;
      CHECK(diag_mm > std::hypot(3.0, 4.25));
      CHECK(diag_mm < 11.0);  // grown by the edge shading's reach
    }
  }
}

TEST_CASE("gear_missing_tooth_removes_one_tooth") {
  for (std::uint64_t seed = 1; seed <= 3; ++seed) {
    const Pair pr = render_pair(Product::gear, Defect::gear_missing_tooth, 3.0, seed);
    const double removed = removed_area_mm2(pr, kPpm);
    CAPTURE(seed);
    CHECK(removed > 2.5);  // one of 18 teeth: about half of a 20-degree sector of the tooth ring
    CHECK(removed < 4.5);
    CHECK(removed_area_mm2(pr, kPpm, 7.5 * kPpm) < 0.05);  // the rim below stays
  }
}

TEST_CASE("gear_crack_is_a_thin_dark_line_about_5_mm_long") {
  for (std::uint64_t seed = 1; seed <= 3; ++seed) {
    const Pair pr = render_pair(Product::gear, Defect::gear_crack, 0.0, seed);
    CHECK(identical(pr.good.alpha, pr.bad.alpha));  // nothing falls out
    const cv::Mat mask = changed_mask(pr);
    std::vector<cv::Point> pts;
    cv::findNonZero(mask, pts);
    double longest = 0.0;
    for (const auto& a : pts) {
      for (const auto& b : pts) longest = std::max(longest, std::hypot(a.x - b.x, a.y - b.y));
    }
    const double dark = cv::mean(premultiplied(pr.good) - premultiplied(pr.bad), mask)[0];
    CAPTURE(seed);
    CHECK(longest / kPpm == doctest::Approx(5.0).epsilon(0.25));
    CHECK(dark > 20.0);                                         // darker, not brighter
    CHECK(static_cast<double>(pts.size()) / kPpm < 5.0 * 3.0);  // thin: at most ~3 px wide
  }
}

TEST_CASE("gear_short_shot_misses_20_to_40_percent_of_the_teeth_region") {
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    const Pair pr = render_pair(Product::gear, Defect::gear_short_shot, 0.0, seed);
    const cv::Mat a = alpha_f(pr.good);
    double teeth_region = 0.0;
    for (int y = 0; y < a.rows; ++y) {
      for (int x = 0; x < a.cols; ++x) {
        if (std::hypot(x - pr.good.center_px.x, y - pr.good.center_px.y) > 7.75 * kPpm) {
          teeth_region += a.at<float>(y, x);
        }
      }
    }
    teeth_region /= kPpm * kPpm;
    const double missing_teeth =
        removed_area_mm2(pr, kPpm) - removed_area_mm2(pr, kPpm, 7.75 * kPpm);
    CAPTURE(seed);
    CHECK(missing_teeth / teeth_region > 0.18);
    CHECK(missing_teeth / teeth_region < 0.48);
    CHECK(removed_area_mm2(pr, kPpm, 7.75 * kPpm) > 1.0);  // the ragged front eats into the rim
  }
}

TEST_CASE("can_dent_is_a_shading_blob_10_to_15_mm") {
  for (std::uint64_t seed = 1; seed <= 2; ++seed) {
    const Pair pr = render_pair(Product::can, Defect::can_dent, 1.0, seed);
    CHECK(identical(pr.good.alpha, pr.bad.alpha));
    const cv::Rect box = pr.bad.defect_box_px;
    cv::Mat diff = premultiplied(pr.bad) - premultiplied(pr.good);
    double lo = 0, hi = 0;
    cv::minMaxLoc(diff(box), &lo, &hi);
    CAPTURE(seed);
    CHECK(box.width / kPpm > 10.0);
    CHECK(box.width / kPpm < 17.0);
    CHECK(hi - lo > 60.0);
    cv::Mat strong = cv::abs(diff) > 45.0;  // well above the inspection's usual thresholds
    CHECK(cv::countNonZero(strong) / (kPpm * kPpm) > 5.0);
  }
}

TEST_CASE("can_torn_and_missing_label_show_bare_metal") {
  const Pair torn = render_pair(Product::can, Defect::can_torn_label, -2.0, 3);
  const double torn_mm2 = cv::countNonZero(changed_mask(torn)) / (kPpm * kPpm);
  CHECK(torn_mm2 > 100.0);  // a strip 8-14 mm wide and 25-40 mm long
  CHECK(torn_mm2 < 600.0);
  const Pair missing = render_pair(Product::can, Defect::can_missing_label, -2.0, 3);
  const cv::Rect box = missing.bad.defect_box_px;
  CHECK(box.height / kPpm > 90.0);
  const double changed = cv::countNonZero(changed_mask(missing)(box));
  CHECK(changed / box.area() > 0.6);
  // The bare can no longer carries the label's print: much less contrast inside the label.
  cv::Scalar mg, sg, mb, sb;
  cv::Mat cols_good, cols_bad;
  cv::reduce(premultiplied(missing.good)(box), cols_good, 1, cv::REDUCE_AVG);
  cv::reduce(premultiplied(missing.bad)(box), cols_bad, 1, cv::REDUCE_AVG);
  cv::meanStdDev(cols_good, mg, sg);
  cv::meanStdDev(cols_bad, mb, sb);
  CHECK(sb[0] < 0.5 * sg[0]);  // row profile along the axis: label bands gone
}

TEST_CASE("can_wrong_label_has_similar_brightness_but_ncc_separates_it") {
  const Sprite good = render_part({Product::can, Defect::none, 0.0, 1}, kPpm);
  const Sprite good2 = render_part({Product::can, Defect::none, 0.0, 2}, kPpm);
  CHECK(masked_ncc(good, good2) > 0.99);
  for (std::uint64_t seed = 1; seed <= 3; ++seed) {
    const Sprite wrong = render_part({Product::can, Defect::can_wrong_label, 0.0, seed}, kPpm);
    const double mean_good = cv::mean(good.gray, good.alpha == 255)[0];
    const double mean_wrong = cv::mean(wrong.gray, wrong.alpha == 255)[0];
    CAPTURE(seed);
    CHECK(mean_wrong == doctest::Approx(mean_good).epsilon(0.12));
    CHECK(masked_ncc(good, wrong) < 0.85);
  }
}

TEST_CASE("gain_and_noise_are_applied_as_stated") {
  Sprite flat;
  flat.gray = cv::Mat(82, 82, CV_8UC1, cv::Scalar(150));
  flat.alpha = cv::Mat(82, 82, CV_8UC1, cv::Scalar(0));
  flat.alpha(cv::Rect(1, 1, 80, 80)).setTo(255);
  flat.center_px = {40.5, 40.5};
  const BeltTexture belt(2, kPpm, 200);
  const cv::Rect inner(70, 70, 60, 60);  // well inside the patch placed at (100, 100)
  for (double gain : {0.7, 1.0, 1.3}) {
    for (double sigma : {0.0, 2.0, 5.0}) {
      Optics o;
      o.gain = gain;
      o.noise_sigma = sigma;
      o.noise_seed = 9;
      const cv::Mat f = compose(belt, 0.0, {{&flat, {100.0, 100.0}}}, o, {200, 200});
      cv::Scalar mean, sd;
      cv::meanStdDev(f(inner), mean, sd);
      CAPTURE(gain);
      CAPTURE(sigma);
      CHECK(mean[0] == doctest::Approx(150.0 * gain).epsilon(0.005));
      // Rounding to 8 bits adds 1/12 of a level squared to the variance of a noisy signal.
      const double want_sd = sigma > 0 ? std::sqrt(sigma * sigma + 1.0 / 12.0) : 0.0;
      CHECK(sd[0] == doctest::Approx(want_sd).epsilon(0.08));
    }
  }
}

TEST_CASE("motion_blur_spreads_vertical_edges_along_x_only") {
  Sprite flat;
  flat.gray = cv::Mat(62, 62, CV_8UC1, cv::Scalar(200));
  flat.alpha = cv::Mat(62, 62, CV_8UC1, cv::Scalar(0));
  flat.alpha(cv::Rect(1, 1, 60, 60)).setTo(255);
  flat.center_px = {30.5, 30.5};
  const BeltTexture belt(2, kPpm, 160);
  Optics o = clean_optics();
  const cv::Mat sharp = compose(belt, 0.0, {{&flat, {80.0, 80.0}}}, o, {160, 160});
  o.motion_blur_px = 6.0;
  const cv::Mat blurred = compose(belt, 0.0, {{&flat, {80.0, 80.0}}}, o, {160, 160});
  const auto ramp_width = [](const cv::Mat& line) {  // pixels strictly between 10 % and 90 %
    int n = 0;
    for (int i = 0; i < line.cols; ++i) {
      const int v = line.at<std::uint8_t>(0, i);
      n += (v > 45 + 15 && v < 200 - 15) ? 1 : 0;
    }
    return n;
  };
  const cv::Mat row_sharp = sharp(cv::Rect(20, 80, 40, 1)),
                row_blur = blurred(cv::Rect(20, 80, 40, 1));
  CHECK(ramp_width(row_sharp) <= 1);
  CHECK(ramp_width(row_blur) >= 4);
  CHECK(ramp_width(row_blur) <= 6);
  // Across the belt (a horizontal edge, read down a column) the blur changes nothing.
  const cv::Mat col_sharp = sharp(cv::Rect(80, 20, 1, 40)).t(),
                col_blur = blurred(cv::Rect(80, 20, 1, 40)).t();
  CHECK(ramp_width(col_sharp) <= 1);
  CHECK(ramp_width(col_blur) <= 1);
  CHECK(cv::mean(blurred(cv::Rect(70, 70, 20, 20)))[0] == doctest::Approx(200.0).epsilon(0.005));
}

TEST_CASE("gear_turned_by_one_tooth_pitch_looks_the_same") {
  for (double a : {0.0, 13.0}) {
    const Sprite s0 = render_part({Product::gear, Defect::none, a, 5}, kPpm);
    const Sprite s1 = render_part({Product::gear, Defect::none, a + 360.0 / kGearTeeth, 5}, kPpm);
    const Sprite half = render_part({Product::gear, Defect::none, a + 180.0 / kGearTeeth, 5}, kPpm);
    cv::Mat d1, dh;
    cv::absdiff(premultiplied(s0), premultiplied(s1), d1);
    cv::absdiff(premultiplied(s0), premultiplied(half), dh);
    CAPTURE(a);
    CHECK(cv::mean(d1)[0] < 0.6);
    CHECK(cv::mean(dh)[0] > 5.0 * cv::mean(d1)[0]);  // half a pitch is visibly different
  }
}
