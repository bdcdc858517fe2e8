// Verification on drawn gears: good parts under rotation, +-30 % gain and noise give no defect;
// a 9 x 6 px notch in a tooth is reported with its box over the notch.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdlib>
#include <numbers>
#include <random>

#include <opencv2/imgproc.hpp>

#include "cell/vision/verify.hpp"

using namespace cell::vision;

namespace {

constexpr int kTeeth = 12;
constexpr double kRoot = 38, kTip = 46, kHole = 9;
constexpr int kShift = 4;  // fillPoly fractional bits
constexpr double kOne = 1 << kShift;

struct GearPose {
  double x, y, angle;  // centre, degrees (cv::getRotationMatrix2D convention)
};

// Maps a point given in the gear's own frame (x right, y down, at angle 0) to the image.
cv::Point2d place(const GearPose& g, double u, double v) {
  const double r = g.angle * std::numbers::pi / 180.0, c = std::cos(r), s = std::sin(r);
  return {g.x + c * u + s * v, g.y - s * u + c * v};
}

cv::Point fixed(cv::Point2d p) {
  return {static_cast<int>(std::lround(p.x * kOne)), static_cast<int>(std::lround(p.y * kOne))};
}

std::vector<cv::Point> gear_outline(const GearPose& g) {
  std::vector<cv::Point> pts;
  const int per_tooth = 24;
  for (int i = 0; i < kTeeth * per_tooth; ++i) {
    const double t = 2 * std::numbers::pi * i / (kTeeth * per_tooth);
    const double phase = std::fmod(i, per_tooth) / per_tooth;  // 0..1 within one tooth pitch
    // Trapezoid teeth: flank, tip, flank, root.
    double r = kRoot;
    if (phase < 0.15) r = kRoot + (kTip - kRoot) * phase / 0.15;
    else if (phase < 0.5) r = kTip;
    else if (phase < 0.65) r = kTip - (kTip - kRoot) * (phase - 0.5) / 0.15;
    pts.push_back(fixed(place(g, r * std::cos(t), r * std::sin(t))));
  }
  return pts;
}

// Tooth k's tip centre angle in the gear frame (radians).
double tooth_tip_angle(int k) { return 2 * std::numbers::pi * (k + 0.325) / kTeeth; }

// The notch: 9 px along the rim, 6 px deep from the tip, centred on tooth k. Gear-frame corners.
std::vector<cv::Point2d> notch_corners(int k) {
  const double t = tooth_tip_angle(k), c = std::cos(t), s = std::sin(t);
  std::vector<cv::Point2d> q;
  for (auto [along, depth] : {std::pair{-4.5, 0.0}, {4.5, 0.0}, {4.5, 6.0}, {-4.5, 6.0}}) {
    const double r = kTip + 1.0 - depth;  // start just outside the tip so the cut is clean
    q.emplace_back(r * c - along * s, r * s + along * c);
  }
  return q;
}

void draw_gear(cv::Mat& img, const GearPose& g, double body, double belt, int notch_tooth) {
  std::vector<std::vector<cv::Point>> poly{gear_outline(g)};
  cv::fillPoly(img, poly, cv::Scalar(body), cv::LINE_AA, kShift);
  cv::circle(img, fixed(place(g, 0, 0)), static_cast<int>(kHole * kOne), cv::Scalar(belt), cv::FILLED, cv::LINE_AA, kShift);
  // An off-centre mark and a face ring make the orientation unique and give texture.
  cv::circle(img, fixed(place(g, 22, 0)), static_cast<int>(6 * kOne), cv::Scalar(body * 0.45), cv::FILLED, cv::LINE_AA, kShift);
  cv::circle(img, fixed(place(g, 0, 0)), static_cast<int>(28 * kOne), cv::Scalar(body * 0.8), 2, cv::LINE_AA, kShift);
  if (notch_tooth >= 0) {
    std::vector<cv::Point> q;
    for (const cv::Point2d& c : notch_corners(notch_tooth)) q.push_back(fixed(place(g, c.x, c.y)));
    std::vector<std::vector<cv::Point>> qq{q};
    cv::fillPoly(img, qq, cv::Scalar(belt), cv::LINE_AA, kShift);
  }
}

constexpr double kBody = 170, kBelt = 70;
constexpr int kT = 101;  // template side

cv::Mat gear_template() {
  cv::Mat t(kT, kT, CV_8UC1, cv::Scalar(kBelt));
  draw_gear(t, {(kT - 1) / 2.0, (kT - 1) / 2.0, 0}, kBody, kBelt, -1);
  return t;
}

cv::Mat gear_mask() {
  cv::Mat m(kT, kT, CV_8UC1, cv::Scalar(0));
  std::vector<std::vector<cv::Point>> poly{gear_outline({(kT - 1) / 2.0, (kT - 1) / 2.0, 0})};
  cv::fillPoly(m, poly, cv::Scalar(255), cv::LINE_8, kShift);
  return m;
}

struct Scene {
  cv::Mat image;
  GearPose pose;
  int notch = -1;
};

Scene make_scene(std::mt19937& rng, bool notched) {
  std::uniform_real_distribution<double> ux(80, 240), uy(80, 160), ua(-180, 180), ug(0.7, 1.3);
  Scene s;
  s.pose = {ux(rng), uy(rng), ua(rng)};
  s.notch = notched ? static_cast<int>(rng() % kTeeth) : -1;
  cv::Mat img(240, 320, CV_8UC1, cv::Scalar(kBelt));
  draw_gear(img, s.pose, kBody, kBelt, s.notch);
  // Lighting: gain change on the whole frame, then sensor noise sigma 3.
  const double gain = ug(rng);
  cv::Mat f;
  img.convertTo(f, CV_32F, gain);
  cv::Mat noise(img.size(), CV_32F);
  cv::randn(noise, 0, 3.0);
  f += noise;
  f.convertTo(s.image, CV_8U);
  return s;
}

cv::Rect notch_box(const Scene& s) {
  std::vector<cv::Point2f> pts;
  for (const cv::Point2d& c : notch_corners(s.notch)) {
    const cv::Point2d p = place(s.pose, c.x, c.y);
    pts.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y));
  }
  return cv::boundingRect(pts);
}

const MatchModel& gear_model() {
  static const MatchModel m = MatchModel::train(gear_template(), gear_mask(), ModelParams{});
  return m;
}

Match locate(const Scene& s) {
  Searcher searcher;
  SearchParams sp;
  sp.min_score = 0.6;
  const auto found = searcher.find(gear_model(), s.image, sp);
  REQUIRE(found.size() == 1);
  return found[0];
}

int trials() {
  const char* e = std::getenv("CELL_VISION_TRIALS");
  return e ? std::max(1, std::atoi(e)) * 10 : 40;
}

}  // namespace

TEST_CASE("good gears give no defect; notched gears are reported with the box over the notch") {
  std::mt19937 rng(42);
  cv::setRNGSeed(42);
  const VerifyParams vp;
  double worst_good = 0, weakest_notch = 1e9;
  const int n = trials();
  for (int i = 0; i < n; ++i) {
    const Scene s = make_scene(rng, false);
    const Match m = locate(s);
    CAPTURE(i); CAPTURE(s.pose.x); CAPTURE(s.pose.y); CAPTURE(s.pose.angle);
    CHECK(std::hypot(m.center_px.x - s.pose.x, m.center_px.y - s.pose.y) < 0.5);
    const Verification v = verify(gear_model(), s.image, m, vp);
    CHECK(v.defects.empty());
    for (const DefectRegion& d : v.defects) worst_good = std::max(worst_good, d.area_px);
    CHECK(v.size_along_px == doctest::Approx(2 * kTip).epsilon(0.05));
    CHECK(v.size_across_px == doctest::Approx(2 * kTip).epsilon(0.05));
    CHECK(v.gain > 0.6);
    CHECK(v.score > 0.95);
  }
  for (int i = 0; i < n; ++i) {
    const Scene s = make_scene(rng, true);
    const Match m = locate(s);
    const Verification v = verify(gear_model(), s.image, m, vp);
    CAPTURE(i); CAPTURE(s.notch); CAPTURE(s.pose.angle);
    REQUIRE_FALSE(v.defects.empty());
    const cv::Rect truth = notch_box(s);
    bool over = false;
    for (const DefectRegion& d : v.defects) over = over || (d.box_px & truth).area() > 0;
    CHECK(over);
    CHECK(v.defects.size() == 1);
    weakest_notch = std::min(weakest_notch, v.defects[0].area_px);
  }
  MESSAGE(n << " good + " << n << " notched; largest false region " << worst_good << " px, smallest notch region "
            << weakest_notch << " px");
}

TEST_CASE("a learned tolerance keeps good parts clean and still finds the notch") {
  std::mt19937 rng(7);
  cv::setRNGSeed(7);
  std::vector<GoodSample> good;
  for (int i = 0; i < 15; ++i) {
    const Scene s = make_scene(rng, false);
    good.push_back({s.image, locate(s)});
  }
  VerifyParams vp;
  vp.learned_tolerance = learn_tolerance(gear_model(), good);
  REQUIRE(vp.learned_tolerance.size() == gear_model().template_size());
  for (int i = 0; i < 20; ++i) {
    const Scene s = make_scene(rng, i % 2 == 1);
    const Verification v = verify(gear_model(), s.image, locate(s), vp);
    CAPTURE(i);
    if (s.notch < 0) {
      CHECK(v.defects.empty());
    } else {
      REQUIRE_FALSE(v.defects.empty());
      CHECK((v.defects[0].box_px & notch_box(s)).area() > 0);
    }
  }
}

TEST_CASE("a dark spot on the face is a defect; area and box are in image px") {
  std::mt19937 rng(3);
  Scene s = make_scene(rng, false);
  const cv::Point2d p = place(s.pose, -15, 12);
  cv::rectangle(s.image, cv::Rect(static_cast<int>(p.x) - 3, static_cast<int>(p.y) - 3, 7, 7), cv::Scalar(20), cv::FILLED);
  const Verification v = verify(gear_model(), s.image, locate(s), VerifyParams{});
  REQUIRE(v.defects.size() == 1);
  CHECK(v.defects[0].area_px == doctest::Approx(49).epsilon(0.35));
  CHECK(v.defects[0].box_px.contains(cv::Point(static_cast<int>(p.x), static_cast<int>(p.y))));
  CHECK(v.defects[0].max_deviation > 60);
}

TEST_CASE("a defect over a small hole in the care mask is judged on the filled mask; large holes stay") {
  // A care mask with a small hole (a pixel patch teach found unstable) where the spot will be, and
  // a large one elsewhere; both enclosed by the part.
  cv::Mat care = gear_mask();
  const int c = (kT - 1) / 2;
  cv::rectangle(care, cv::Rect(c - 15 - 3, c + 12 - 3, 7, 7), cv::Scalar(0), cv::FILLED);  // 49 px
  cv::rectangle(care, cv::Rect(c + 5, c - 25, 14, 14), cv::Scalar(0), cv::FILLED);        // 196 px
  const cv::Mat judged = with_small_holes_filled(care, 100);
  CHECK(cv::countNonZero(judged(cv::Rect(c - 18, c + 9, 7, 7))) == 49);  // the small hole: care again
  CHECK(cv::countNonZero(judged(cv::Rect(c + 5, c - 25, 14, 14))) == 0);  // the large one: kept
  CHECK(cv::countNonZero(judged) == cv::countNonZero(care) + 49);
  // The belt around the part is not a hole: it touches the border.
  CHECK(judged.at<std::uint8_t>(0, 0) == 0);

  const MatchModel holed = MatchModel::train(gear_template(), care, ModelParams{});
  std::mt19937 rng(3);
  Scene s = make_scene(rng, false);
  const cv::Point2d p = place(s.pose, -15, 12);
  cv::rectangle(s.image, cv::Rect(static_cast<int>(p.x) - 3, static_cast<int>(p.y) - 3, 7, 7), cv::Scalar(20), cv::FILLED);
  Searcher searcher;
  SearchParams sp;
  sp.min_score = 0.6;
  const auto found = searcher.find(holed, s.image, sp);
  REQUIRE(found.size() == 1);
  VerifyParams vp;
  CHECK(verify(holed, s.image, found[0], vp).defects.empty());  // hidden by the hole
  vp.judged_mask = judged;
  const Verification v = verify(holed, s.image, found[0], vp);
  REQUIRE(v.defects.size() == 1);
  CHECK(v.defects[0].box_px.contains(cv::Point(static_cast<int>(p.x), static_cast<int>(p.y))));
}
