// Parts the simulator does not draw (a washer, a hex nut; drawn by drawn_parts.hpp), taught by the
// teach code path from crops and found and judged in whole frames by the Inspector the line runs.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <random>

#include "cell/line/inspector.hpp"
#include "cell/app/teach.hpp"
#include "drawn_parts.hpp"

using namespace cell;

namespace {

constexpr double kPxPerMm = 4.0;

drawn::Part washer24() { return drawn::washer(12.0 * kPxPerMm, 6.5 * kPxPerMm); }

// A washer with a defect: a notch cut from the rim (kind 0), a dark stain (1), a crack (2).
drawn::Part damaged_washer(int kind) {
  const drawn::Part w = washer24();
  return {[=](double x, double y) {
            const double v = w.shade(x, y);
            if (std::isnan(v)) return v;
            if (kind == 0 && x > 10.0 * kPxPerMm && std::abs(y) < 1.5 * kPxPerMm) return drawn::kBelt;
            if (kind == 1 && std::hypot(x + 4 * kPxPerMm, y - 6 * kPxPerMm) < 1.5 * kPxPerMm) return 80.0;
            if (kind == 2 && std::abs(y - 0.3 * x) < 1.0 && x < -7 * kPxPerMm) return 60.0;
            return v;
          },
          w.radius_px};
}

cv::Mat sample(const drawn::Part& part, cv::Size size, drawn::Pose pose, int seed) {
  cv::Mat img = drawn::belt(size, seed);
  drawn::place(img, part, pose);
  drawn::light(img, 1.0, 0.0, 0.0, 1.5, seed);
  return img;
}

}  // namespace

TEST_CASE("a washer taught from 152 px crops is found in whole 640x480 and 400x300 frames") {
  std::mt19937 rng(13);
  std::uniform_real_distribution<double> jitter(-6, 6), turn(-180, 180);
  std::vector<app::TeachSample> good, bad;
  for (int i = 0; i < 8; ++i)
    good.push_back({"good" + std::to_string(i), sample(washer24(), {152, 152}, {75.5 + jitter(rng), 75.5 + jitter(rng), turn(rng)}, 100 + i)});
  for (int i = 0; i < 4; ++i)
    bad.push_back({"bad" + std::to_string(i), sample(damaged_washer(i % 3), {152, 152}, {75.5 + jitter(rng), 75.5 + jitter(rng), turn(rng)}, 200 + i)});
  app::TeachOptions o;
  o.name = "washer24";
  o.number = 7;
  o.px_per_mm = kPxPerMm;
  const app::TeachResult taught = app::teach_recipe(good, bad, o);
  INFO(taught.summary);
  INFO(taught.error);
  REQUIRE(taught.recipe);
  MESSAGE(taught.summary);
  // A washer looks the same at every angle: no angle search, angle 0, and teach says so.
  CHECK(taught.summary.find("symmetric under every turn") != std::string::npos);
  CHECK(taught.recipe->angle_min_deg == 0.0);
  CHECK(taught.recipe->angle_max_deg == 0.0);
  calibration::BeltFrame frame;
  frame.px_per_mm = kPxPerMm;
  line::Inspector inspector(*taught.recipe, frame);
  std::uniform_real_distribution<double> ux(70, 570), uy(70, 410), ux2(70, 330), uy2(70, 230);
  int found = 0, trials = 0;
  for (int k = 0; k < 30; ++k) {
    for (cv::Size size : {cv::Size(640, 480), cv::Size(400, 300)}) {
      const bool big = size.width == 640;
      const drawn::Pose truth{big ? ux(rng) : ux2(rng), big ? uy(rng) : uy2(rng), turn(rng)};
      const cv::Mat img = sample(washer24(), size, truth, 300 + k);
      const auto all = inspector.inspect_all(img, taught.recipe->max_parts_in_view);
      ++trials;
      CAPTURE(size.width); CAPTURE(truth.x); CAPTURE(truth.y);
      REQUIRE(!all.empty());
      CAPTURE(all.front().center_px.x); CAPTURE(all.front().center_px.y); CAPTURE(all.front().score);
      const bool hit = std::hypot(all.front().center_px.x - truth.x, all.front().center_px.y - truth.y) < 0.25;
      CHECK(hit);
      CHECK(all.front().verdict.accept);
      CHECK(all.front().angle_deg == 0.0);
      found += hit;
    }
  }
  MESSAGE("washer found " << found << " of " << trials);
  // Its bore is a through-hole: a washer whose bore is not punched, or half covered, is rejected
  // for that, whatever the light.
  CHECK(taught.summary.find("1 through-hole") != std::string::npos);
  std::uniform_real_distribution<double> ugain(0.85, 1.15);
  for (int k = 0; k < 6; ++k) {
    const bool half = k % 2 == 1;
    const drawn::Part w = washer24();
    const drawn::Part unpunched{[=](double x, double y) {
                                  const double v = w.shade(x, y);
                                  if (!std::isnan(v) || std::hypot(x, y) > 6.5 * kPxPerMm || (half && x < 0)) return v;
                                  return 200.0;  // the ring's inner grey
                                },
                                w.radius_px};
    cv::Mat img = drawn::belt({640, 480}, 700 + k);
    const drawn::Pose truth{ux(rng), uy(rng), turn(rng)};
    drawn::place(img, unpunched, truth);
    drawn::light(img, ugain(rng), 0.0, 0.1, 1.5, 700 + k);
    const auto all = inspector.inspect_all(img, 1);
    CAPTURE(k); CAPTURE(half);
    REQUIRE(!all.empty());
    const std::string reason = line::to_string(all.front().verdict.reason);
    CAPTURE(reason); CAPTURE(all.front().score);
    CHECK(std::hypot(all.front().center_px.x - truth.x, all.front().center_px.y - truth.y) < 2.0);
    CHECK(all.front().verdict.reason == line::Reason::missing_hole);
  }
}

namespace {

drawn::Part hex_nut() { return drawn::polygon(6, 9.0 * kPxPerMm, 4.0 * kPxPerMm); }

// A nut with a defect: a corner chipped off (0), a dark burn (1), a crack across a face (2), the
// bore not drilled (3), the bore half covered (4).
drawn::Part damaged_nut(int kind) {
  const drawn::Part n = hex_nut();
  return {[=](double x, double y) {
            const bool bore = std::hypot(x, y) < 4.0 * kPxPerMm;
            if (bore && (kind == 3 || (kind == 4 && y > 0))) return 185 + 0.4 * x - 0.08 * y;  // the nut's metal
            const double v = n.shade(x, y);
            if (std::isnan(v)) return v;
            if (kind == 0 && x > 6.0 * kPxPerMm && std::abs(y) < 2.5 * kPxPerMm) return drawn::kBelt;
            if (kind == 1 && std::hypot(x + 5 * kPxPerMm, y - 3 * kPxPerMm) < 1.3 * kPxPerMm) return 70.0;
            if (kind == 2 && std::abs(x - 0.5 * y) < 1.2 && y > 4.5 * kPxPerMm) return 60.0;
            return v;
          },
          n.radius_px};
}

}  // namespace

// Under a sanitizer, NCC only: each teach takes minutes there, and the three methods share every
// code path but the score, whose kernels test_vision_scores checks under the sanitizers too.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
constexpr recipes::MatchMethod kNutMethods[] = {recipes::MatchMethod::ncc};
#else
constexpr recipes::MatchMethod kNutMethods[] = {recipes::MatchMethod::l1, recipes::MatchMethod::l2, recipes::MatchMethod::ncc};
#endif

TEST_CASE("hex nuts taught with l1, l2 and ncc reject no good nut under gain 0.85..1.15 and vignetting") {
  for (recipes::MatchMethod method : kNutMethods) {
    const std::string method_name = recipes::to_string(method);
    CAPTURE(method_name);
    std::mt19937 rng(31);
    std::uniform_real_distribution<double> jitter(-6, 6), turn(-180, 180);
    std::vector<app::TeachSample> good, bad;
    for (int i = 0; i < 8; ++i)
      good.push_back({"good" + std::to_string(i), sample(hex_nut(), {152, 152}, {75.5 + jitter(rng), 75.5 + jitter(rng), turn(rng)}, 400 + i)});
    for (int i = 0; i < 4; ++i)
      bad.push_back({"bad" + std::to_string(i), sample(damaged_nut(i % 3), {152, 152}, {75.5 + jitter(rng), 75.5 + jitter(rng), turn(rng)}, 500 + i)});
    app::TeachOptions o;
    o.name = "nut";
    o.number = 8;
    o.px_per_mm = kPxPerMm;
    o.method = method;
    const app::TeachResult taught = app::teach_recipe(good, bad, o);
    INFO(taught.summary);
    INFO(taught.error);
    REQUIRE(taught.recipe);
    CHECK(taught.summary.find("6-fold symmetric") != std::string::npos);
    calibration::BeltFrame frame;
    frame.px_per_mm = kPxPerMm;
    line::Inspector inspector(*taught.recipe, frame);
    std::uniform_real_distribution<double> ux(70, 570), uy(70, 410), ugain(0.85, 1.15);
    int false_rejects = 0, escapes = 0, goods = 0, bads = 0;
    // 54 nuts, a quarter defective; CELL_DRAWN_PARTS=N judges N (the 200).
    const char* count = std::getenv("CELL_DRAWN_PARTS");
    const int parts = count ? std::max(8, std::atoi(count)) : 54;
    for (int k = 0; k < parts; ++k) {
      const bool is_good = k % 4 != 0;
      const drawn::Pose truth{ux(rng), uy(rng), turn(rng)};
      cv::Mat img = drawn::belt({640, 480}, 600 + k);
      const int kind = (k / 4) % 5;
      drawn::place(img, is_good ? hex_nut() : damaged_nut(kind), truth);
      drawn::light(img, ugain(rng), 0.0, 0.1, 1.5, 600 + k);
      const auto all = inspector.inspect_all(img, 1);
      const bool accepted = !all.empty() && all.front().verdict.accept &&
                            std::hypot(all.front().center_px.x - truth.x, all.front().center_px.y - truth.y) < 1.0;
      CAPTURE(k); CAPTURE(is_good); CAPTURE(kind);
      if (!all.empty()) {
        CAPTURE(all.front().score); const std::string reason = line::to_string(all.front().verdict.reason); CAPTURE(reason); CAPTURE(all.front().defects.size()); CAPTURE(all.front().size_along_mm);
        CHECK(accepted == is_good);
        if (!is_good && kind >= 3) CHECK(all.front().verdict.reason == line::Reason::missing_hole);  // a reason of its own
      }
      else CHECK_FALSE(is_good);
      (is_good ? goods : bads)++;
      false_rejects += is_good && !accepted;
      escapes += !is_good && accepted;
    }
    MESSAGE(std::string(recipes::to_string(method)) << ": " << goods << " good nuts, " << false_rejects << " rejected; " << bads << " bad, "
                                       << escapes << " accepted; min_score " << taught.recipe->min_score);
  }
}
