// The reject aim over many seeds: the simulated line (virtual time) at 40 and at 2000 mm/s, 200
// parts of each product per seed, and the worst strike of every seed against the 1 mm target.
// The suite runs 2 seeds of 30 parts; CELL_AIM=long the 100 seeds of 200 parts (CELL_AIM_SEEDS,
// CELL_AIM_FIRST_SEED and CELL_AIM_PARTS change the count, the first seed and the parts). Seed 30's
// first 8 cans run always: one of them was once never judged and struck 44 mm from its edge.
#include <doctest/doctest.h>

#include <algorithm>
#include <cstdlib>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "cell/app/sim_run.hpp"

namespace {

bool long_run() {
  const char* v = std::getenv("CELL_AIM");
  return v && std::string(v) == "long";
}

int env_int(const char* name, int fallback) {
  const char* v = std::getenv(name);
  return v ? std::max(1, std::atoi(v)) : fallback;
}

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1) + 0.5);
  return v[std::min(i, v.size() - 1)];
}

}  // namespace

TEST_CASE("every seed's worst strike is within 1 mm of the rejected part's leading edge at 40 and 2000 mm/s") {
  const int seeds = env_int("CELL_AIM_SEEDS", long_run() ? 100 : 2), parts = env_int("CELL_AIM_PARTS", long_run() ? 200 : 30);
  const int first = env_int("CELL_AIM_FIRST_SEED", 1);
  std::map<std::pair<double, std::string>, std::vector<double>> worst;  // per speed and product, one per seed
  for (int seed = first; seed < first + seeds; ++seed)  // seed outermost: a cut-short long run has both speeds
    for (double speed : {40.0, 2000.0}) {
      cell::app::SimRunOptions o;
      o.product = "both";
      o.parts = parts;
      o.speed_mm_s = speed;
      o.defect_rate = 0.25;
      o.seed = static_cast<std::uint64_t>(seed);
      o.recipes_dir = CELL_SOURCE_DIR "/recipes/products";
      const auto r = cell::app::run_simulated_line(o, false);
      REQUIRE(r.tables.size() == 2);
      for (const auto& t : r.tables) {
        CAPTURE(seed); CAPTURE(speed); CAPTURE(t.label);
        REQUIRE(t.truth);
        REQUIRE(t.arm);
        CHECK(t.truth->escapes == 0);
        CHECK(t.truth->false_rejects == 0);
        CHECK(t.arm->rejected_not_struck == 0);
        CHECK(t.arm->strikes_on_wrong_part == 0);
        CHECK(t.arm->strikes > 0);  // the seed did reject something to aim at
        CHECK(t.arm->error_max_mm < 1.0);
        MESSAGE("seed " << seed << " " << t.label << " at " << speed << " mm/s: " << t.arm->strikes << " strikes, worst "
                        << t.arm->error_max_mm << " mm, mean " << t.arm->error_mean_mm << " mm");
        worst[{speed, t.label}].push_back(t.arm->error_max_mm);
      }
    }
  for (const auto& [key, w] : worst)
    MESSAGE(key.second << " at " << key.first << " mm/s, " << w.size() << " seeds x " << parts << " parts: worst strike per seed min "
                       << quantile(w, 0) << " median " << quantile(w, 0.5) << " p95 " << quantile(w, 0.95) << " max " << quantile(w, 1)
                       << " mm");
}

TEST_CASE("a can that matches as poorly all along its axis is judged on a view and struck at its leading edge") {
  // Seed 30's fifth can has no label: it correlates about 0.54 wherever it is placed along its
  // axis (across the belt). A pose is scored wherever its care pixels lie in the frame, and teach
  // made the can's ends don't-care, so its best pose slid across the belt until those ends left the
  // frame's side: never wholly in view, the can left unjudged, aimed by the edges noted on its
  // views (a leaving can's fragment among them), and was struck 44 mm from its edge.
  for (double speed : {40.0, 2000.0}) {
    cell::app::SimRunOptions o;
    o.product = "can";
    o.parts = 8;
    o.speed_mm_s = speed;
    o.defect_rate = 0.25;
    o.seed = 30;
    o.recipes_dir = CELL_SOURCE_DIR "/recipes/products";
    const auto r = cell::app::run_simulated_line(o, false);
    REQUIRE(r.tables.size() == 1);
    const auto& t = r.tables.front();
    CAPTURE(speed);
    REQUIRE(t.truth);
    REQUIRE(t.arm);
    CHECK(t.truth->escapes == 0);
    CHECK(t.truth->false_rejects == 0);
    CHECK(t.counters.rejected_by_reason[static_cast<std::size_t>(cell::line::Reason::not_inspected)] == 0);
    CHECK(t.arm->rejected_not_struck == 0);
    CHECK(t.arm->strikes_on_wrong_part == 0);
    CHECK(t.arm->strikes >= 2);
    CHECK(t.arm->error_max_mm < 1.0);
  }
}
