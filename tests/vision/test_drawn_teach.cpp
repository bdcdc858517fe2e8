// Parts the simulator does not draw (a washer, a hex nut; drawn by drawn_parts.hpp), taught by the
// teach code path from crops and found and judged in whole frames by the Inspector the line runs.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdlib>
#include <random>

#include "cell/app/inspector.hpp"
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
  calibration::BeltFrame frame;
  frame.px_per_mm = kPxPerMm;
  app::Inspector inspector(*taught.recipe, frame);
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
      const bool hit = std::hypot(all.front().center_px.x - truth.x, all.front().center_px.y - truth.y) < 1.0;
      CHECK(hit);
      CHECK(all.front().verdict.accept);
      found += hit;
    }
  }
  MESSAGE("washer found " << found << " of " << trials);
}
