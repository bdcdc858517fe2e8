// Property: the search finds every drawn instance that the reference (reference_search.hpp: every
// integer position within +-2 px and every full-resolution angle step within +-2 steps of the
// drawn pose, then the continuous maximum) scores above min_score, at the reference's pose within
// 0.1 px and 0.1 deg. Products and scenes are drawn by drawn_parts.hpp (not the simulator): rings,
// discs, polygons, gears, labels, low-texture slabs; textured and plain belts; several instances;
// noise and gain changes. CELL_VISION_PROPERTY_CASES=N runs N cases (default 60).
#include <doctest/doctest.h>

#include <cmath>
#include <cstdlib>
#include <random>

#include "cell/vision/match.hpp"
#include "drawn_parts.hpp"
#include "reference_search.hpp"

using namespace cell::vision;

namespace {

int cases() {
  const char* e = std::getenv("CELL_VISION_PROPERTY_CASES");
  return e ? std::max(1, std::atoi(e)) : 60;
}

drawn::Part product(int kind, double r, int seed) {
  switch (kind) {
    case 0: return drawn::washer(r, 0.55 * r);
    case 1: return drawn::disc(r);
    case 2: return drawn::polygon(5 + seed % 3, r, 0.3 * r);
    case 3: return drawn::gear(12 + seed % 9, 0.8 * r, r, 0.25 * r);
    case 4: return drawn::label(1.6 * r, 1.0 * r, seed);
    default: return drawn::plain_slab(1.6 * r, 1.1 * r, 135);
  }
}

}  // namespace

TEST_CASE("the search finds every instance the reference scores above min_score, at its pose") {
  std::mt19937 rng(4242);
  int n = 0, misses = 0, instances = 0;
  double worst_px = 0, worst_deg = 0;
  for (int k = 0; k < cases(); ++k) {
    const int kind = k % 6;
    std::uniform_int_distribution<int> side(32, k % 10 == 0 ? 256 : 128);
    const int size = side(rng) | 1;  // odd: the template centre on a pixel
    const double r = 0.4 * size;
    const drawn::Part part = product(kind, r, k);
    const bool textured = k % 2 == 0;
    const cv::Mat tbelt = drawn::belt({size, size}, 1000 + k, 90, textured ? 20 : 0);
    const cv::Mat templ = drawn::template_of(part, size, tbelt);
    const cv::Size ss = k % 10 == 0 ? cv::Size(1280, 1024) : (k % 3 == 0 ? cv::Size(640, 480) : cv::Size(400, 320));
    if (ss.width < 2 * size + 40 || ss.height < 2 * size + 40) continue;
    cv::Mat scene = drawn::belt(ss, 2000 + k, 90, textured ? 20 : 0);
    // Up to three instances on a grid of cells, each anywhere in its cell at any angle.
    std::vector<drawn::Pose> truth;
    const int cols = std::max(1, ss.width / (size + 30)), rows = std::max(1, ss.height / (size + 30));
    const int count = 1 + k % 3;
    for (int i = 0; i < count && i < cols * rows; ++i) {
      const int cx = i % cols, cy = i / cols;
      const double cw = static_cast<double>(ss.width) / cols, ch = static_cast<double>(ss.height) / rows;
      std::uniform_real_distribution<double> jx(-0.5 * (cw - size - 20), 0.5 * (cw - size - 20));
      std::uniform_real_distribution<double> jy(-0.5 * (ch - size - 20), 0.5 * (ch - size - 20)), ua(-180, 180);
      truth.push_back({(cx + 0.5) * cw + jx(rng), (cy + 0.5) * ch + jy(rng), ua(rng), 1});
    }
    for (const drawn::Pose& p : truth) drawn::place(scene, part, p);
    std::uniform_real_distribution<double> ug(0.85, 1.15);
    drawn::light(scene, ug(rng), 0, 0, 1.5, k);
    const MatchModel model = MatchModel::train(templ, cv::Mat(), ModelParams{});
    SearchParams sp;
    sp.min_score = 0.7;
    sp.max_matches = static_cast<int>(truth.size());
    Searcher searcher;
    const auto found = searcher.find(model, scene, sp);
    ++n;
    const reference::Points pts = reference::points_of(templ, cv::Mat());
    const double step = std::min(1.0, std::atan(2.0 / size) * 180.0 / std::numbers::pi);
    for (const drawn::Pose& p : truth) {
      double ref_score = 0;
      const reference::Pose ref = reference::best_near(scene, pts, {p.x, p.y, p.angle_deg, 1}, 2, 2, step, false, ref_score);
      if (ref_score < sp.min_score) continue;
      ++instances;
      // Symmetric products match at several angles: the pose is right when the found angle is any
      // angle at which the reference scores as well.
      const Match* hit = nullptr;
      for (const Match& m : found)
        if (std::hypot(m.center_px.x - ref.x, m.center_px.y - ref.y) < 1.0) hit = &m;
      CAPTURE(k); CAPTURE(kind); CAPTURE(size); CAPTURE(textured); CAPTURE(ss.width); CAPTURE(p.x); CAPTURE(p.y);
      CAPTURE(p.angle_deg); CAPTURE(ref_score); CAPTURE(model.description());
      CHECK(hit != nullptr);
      if (!hit) {
        ++misses;
        continue;
      }
      const double dp = std::hypot(hit->center_px.x - ref.x, hit->center_px.y - ref.y);
      double da = reference::angle_diff(hit->angle_deg, ref.angle_deg);
      if (da > 0.1) {
        const double at_found = reference::ncc(scene, pts, {ref.x, ref.y, hit->angle_deg, 1});
        if (at_found > ref_score - 1e-3) da = 0;  // an equally good angle of a symmetric part
      }
      CAPTURE(hit->center_px); CAPTURE(hit->angle_deg); CAPTURE(ref.x); CAPTURE(ref.y); CAPTURE(ref.angle_deg);
      CHECK(dp < 0.1);
      CHECK(da < 0.1);
      worst_px = std::max(worst_px, dp);
      worst_deg = std::max(worst_deg, da);
    }
  }
  MESSAGE("property: " << n << " scenes, " << instances << " instances the reference finds, " << misses << " missed, worst "
                       << worst_px << " px, " << worst_deg << " deg");
  CHECK(instances > n);
}
