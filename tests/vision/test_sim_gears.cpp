// Verification on the simulator's own gear renders (its belt, lighting gain +-30 %, noise, sub-pixel
// placement, any angle): good gears give no defect, every 3 mm x 2 mm notch is reported over the
// notch. Location and verification only (no tracking): this is what the inspection step does with
// a part. CELL_VISION_TRIALS=N runs N * 10 gears of each kind (100 for the 1000-gear check).
#include <doctest/doctest.h>

#include <cmath>
#include <cstdlib>
#include <numbers>
#include <random>
#include <string>

#include <opencv2/imgproc.hpp>

#include "cell/sim/render.hpp"
#include "cell/vision/verify.hpp"

using namespace cell;

namespace {

constexpr double kPxPerMm = 3.0;  // the simulated line's default
constexpr int kRing = 5;
constexpr double kBeltGray = 45;

struct Model {
  vision::MatchModel model;
  cv::Point2d axis_offset;  // gear axis minus template centre, template px
};

// The template as a recipe would hold it: the good gear on plain belt grey, a ring of belt around
// it, and a care mask covering the gear grown by that ring.
Model gear_model() {
  const sim::Sprite s = sim::render_part(sim::PartLook{}, kPxPerMm);
  cv::Mat gray, alpha;
  s.gray.convertTo(gray, CV_32F);
  s.alpha.convertTo(alpha, CV_32F, 1.0 / 255.0);
  cv::Mat composed = gray.mul(alpha) + (1.0 - alpha) * kBeltGray;
  cv::copyMakeBorder(composed, composed, kRing, kRing, kRing, kRing, cv::BORDER_CONSTANT, cv::Scalar(kBeltGray));
  cv::Mat templ;
  composed.convertTo(templ, CV_8U);
  cv::Mat part = s.alpha > 0, mask;
  cv::copyMakeBorder(part, part, kRing, kRing, kRing, kRing, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::dilate(part, mask, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * kRing - 1, 2 * kRing - 1)));
  const cv::Point2d axis = s.center_px + cv::Point2d(kRing, kRing);
  const cv::Point2d tc((templ.cols - 1) / 2.0, (templ.rows - 1) / 2.0);
  return {vision::MatchModel::train(templ, mask, vision::ModelParams{}), axis - tc};
}

int trials() {
  const char* e = std::getenv("CELL_VISION_TRIALS");
  return e ? std::max(1, std::atoi(e)) * 10 : 60;
}

struct Tally {
  int false_reports = 0, missed = 0, boxes_off = 0, not_located = 0;
  double worst_axis_px = 0;
};

// A frame with one simulated gear at a random pose, gain and belt position.
struct Shot {
  sim::Sprite sprite;
  cv::Point2d centre;
  cv::Mat frame;
};

Shot shoot(const sim::BeltTexture& belt, std::mt19937& rng, const sim::PartLook& look, std::uint64_t noise_seed) {
  std::uniform_real_distribution<double> ug(0.7, 1.3), uo(0, 4000), uf(0, 1);
  Shot s;
  s.sprite = sim::render_part(look, kPxPerMm);
  s.centre = cv::Point2d(160 + 40 * uf(rng), 120 + 20 * (uf(rng) - 0.5));
  sim::Optics optics;
  optics.gain = ug(rng);
  optics.noise_sigma = 2.0;
  optics.noise_seed = noise_seed;
  s.frame.create(240, 360, CV_8UC1);
  sim::compose_frame(belt, uo(rng), {sim::PlacedSprite{&s.sprite, s.centre}}, optics, s.frame);
  return s;
}

// Centres within +-10 px of the true one, as a blob centroid would give them.
vision::SearchParams around(cv::Point2d centre) {
  vision::SearchParams sp;
  sp.roi = cv::Rect(static_cast<int>(centre.x) - 10, static_cast<int>(centre.y) - 10, 21, 21);
  sp.min_score = 0.3;
  return sp;
}

// Tolerance learned from good gears on another stretch of belt, other poses and lighting.
cv::Mat learned_tolerance(const Model& m, int samples) {
  const sim::BeltTexture belt(99, kPxPerMm, 240);
  std::mt19937 rng(12345);
  std::uniform_real_distribution<double> ua(-180, 180);
  vision::Searcher searcher;
  std::vector<vision::GoodSample> good;
  for (int i = 0; i < samples; ++i) {
    sim::PartLook look;
    look.angle_deg = ua(rng);
    look.seed = static_cast<std::uint64_t>(5000 + i);
    const Shot s = shoot(belt, rng, look, static_cast<std::uint64_t>(9000 + i));
    const auto f = searcher.find(m.model, s.frame, around(s.centre));
    REQUIRE(f.size() == 1);
    good.push_back({s.frame, f[0]});
  }
  return vision::learn_tolerance(m.model, good);
}

// n good and n defective gears through locate + verify at the given defect threshold.
Tally run_gears(const Model& m, sim::Defect defect, double threshold, int n, const cv::Mat& learned = cv::Mat()) {
  const sim::BeltTexture belt(7, kPxPerMm, 240);
  std::mt19937 rng(99);
  std::uniform_real_distribution<double> ua(-180, 180);
  vision::VerifyParams vp;
  vp.defect_threshold = threshold;
  vp.min_defect_area_px = 1.0 * kPxPerMm * kPxPerMm;  // 1 mm^2, as the recipe states it
  vp.learned_tolerance = learned;
  vision::Searcher searcher;
  std::vector<vision::Match> found;
  Tally tally;
  for (int i = 0; i < 2 * n; ++i) {
    const bool defective = i >= n;
    sim::PartLook look;
    look.defect = defective ? defect : sim::Defect::none;
    look.angle_deg = ua(rng);
    look.seed = static_cast<std::uint64_t>(i);
    const Shot shot = shoot(belt, rng, look, static_cast<std::uint64_t>(1000 + i));
    const sim::Sprite& sprite = shot.sprite;
    const cv::Point2d centre = shot.centre;
    const cv::Mat& frame = shot.frame;
    searcher.find(m.model, frame, around(centre), found);
    if (found.empty()) {
      ++tally.not_located;
      continue;
    }
    // Where the match puts the gear's axis (the template centre need not be on it).
    const double r = found[0].angle_deg * std::numbers::pi / 180.0;
    const cv::Point2d d = m.axis_offset;
    const cv::Point2d axis(found[0].center_px.x + std::cos(r) * d.x + std::sin(r) * d.y,
                           found[0].center_px.y - std::sin(r) * d.x + std::cos(r) * d.y);
    tally.worst_axis_px = std::max(tally.worst_axis_px, std::hypot(axis.x - centre.x, axis.y - centre.y));
    const vision::Verification v = vision::verify(m.model, frame, found[0], vp);
    if (!defective) {
      if (!v.defects.empty()) ++tally.false_reports;
      continue;
    }
    if (v.defects.empty()) {
      ++tally.missed;
      continue;
    }
    // The sprite's defect box, in frame coordinates.
    const cv::Rect truth = sprite.defect_box_px + cv::Point(static_cast<int>(std::lround(centre.x - sprite.center_px.x)),
                                                            static_cast<int>(std::lround(centre.y - sprite.center_px.y)));
    bool over = false;
    for (const auto& def : v.defects) over = over || (def.box_px & truth).area() > 0;
    if (!over) ++tally.boxes_off;
  }
  return tally;
}

}  // namespace

TEST_CASE("simulated gears: no defect on good parts, every notch found with its box over it") {
  const int n = trials();
  const Tally t = run_gears(gear_model(), sim::Defect::gear_notch, 45, n);
  MESSAGE(n << " good + " << n << " notched gears at threshold 45: " << t.false_reports << " false reports, " << t.missed
            << " notches missed, " << t.boxes_off << " boxes off the notch, " << t.not_located
            << " not located; worst axis error " << t.worst_axis_px << " px");
  CHECK(t.not_located == 0);
  CHECK(t.false_reports == 0);
  CHECK(t.missed == 0);
  CHECK(t.boxes_off == 0);
  CHECK(t.worst_axis_px < 0.5);
}

// Every gear defect of the simulator, with a tolerance learned from 40 good gears and a global
// threshold of 12 grey levels. A 0.3 mm crack is about one pixel wide at 3 px/mm and loses most of
// its contrast to resampling: threshold 45 misses it, and even here about one in eight stays below
// the tolerance, so cracks are held to at least 75 % found. Measured with CELL_VISION_TRIALS=100
// (500 + 500 per type): 61 of 500 cracks missed, and one of the 500 good gears reported (0.2 %):
// this setting trades that for the cracks; threshold 45 (the first test) reports none of 1000.
TEST_CASE("simulated gears, learned tolerance: every defect type found, good parts clean") {
  const Model m = gear_model();
  const cv::Mat learned = learned_tolerance(m, 40);
  const int n = std::max(10, trials() / 2);
  for (sim::Defect d : {sim::Defect::gear_missing_tooth, sim::Defect::gear_notch, sim::Defect::gear_crack,
                        sim::Defect::gear_short_shot}) {
    const Tally t = run_gears(m, d, 12, n, learned);
    const std::string name = sim::to_string(d);
    CAPTURE(name);
    MESSAGE(name << ": " << n << " good + " << n << " defective, " << t.false_reports << " false reports, "
                 << t.missed << " missed, " << t.boxes_off << " boxes off the defect");
    CHECK(t.not_located == 0);
    CHECK(t.false_reports == 0);
    CHECK(t.boxes_off == 0);
    if (d == sim::Defect::gear_crack) CHECK(t.missed <= n / 4);
    else CHECK(t.missed == 0);
  }
}
