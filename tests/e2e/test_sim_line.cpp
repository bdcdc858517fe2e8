// End to end: the simulated line through the cell's loop, scored against the simulator's truth.
// Any misjudged part, any part never judged, or a reject that misses fails these tests.
#include <doctest/doctest.h>

#include "cell/app/sim_run.hpp"

using cell::app::RunTable;
using cell::app::SimRunOptions;
using cell::app::sum_tables;

namespace {

SimRunOptions short_run(double speed_mm_s, int parts, std::uint64_t seed) {
  SimRunOptions o;
  o.product = "both";
  o.parts = parts;
  o.speed_mm_s = speed_mm_s;
  o.defect_rate = 0.4;
  o.seed = seed;
  o.recipes_dir = CELL_SOURCE_DIR "/recipes/products";
  return o;
}

void check_perfect(const RunTable& t, int parts) {
  INFO("product ", t.label, " at ", t.belt_speed_mm_s, " mm/s");
  CHECK(t.truth->parts_on_belt == static_cast<std::uint64_t>(parts));
  CHECK(t.counters.parts == t.truth->parts_on_belt);  // one verdict per part, no more
  CHECK(t.truth->escapes == 0);
  CHECK(t.truth->false_rejects == 0);
  CHECK(t.truth->never_judged == 0);
  CHECK(t.truth->duplicate_verdicts == 0);
  CHECK(t.truth->correct_accepts + t.truth->correct_rejects == t.truth->parts_on_belt);
  CHECK(t.truth->defective_on_belt > 0);  // the run did exercise defects
  CHECK(t.arm->strikes_on_wrong_part == 0);
  CHECK(t.arm->rejected_not_struck == 0);
  CHECK(t.arm->strikes == t.counters.rejected);
  // The target: the arm strikes every rejected part within 1 mm of its leading edge (the
  // rendered silhouette's, as the simulated arm meets it).
  CHECK(t.arm->error_mean_mm < 0.5);
  CHECK(t.arm->error_max_mm < 1.0);
}

}  // namespace

TEST_CASE("a short run at the seed's 40 mm/s judges every part right and strikes every reject") {
  const auto r = cell::app::run_simulated_line(short_run(40.0, 16, 11), false);
  REQUIRE(r.tables.size() == 2);
  for (const auto& t : r.tables) check_perfect(t, 16);
}

TEST_CASE("a short run at 2000 mm/s judges every part right and strikes every reject") {
  const auto r = cell::app::run_simulated_line(short_run(2000.0, 16, 12), false);
  REQUIRE(r.tables.size() == 2);
  for (const auto& t : r.tables) check_perfect(t, 16);
}

// The table without the figures that measure this machine's CPU (processing time is wall-clock
// even on virtual time); everything else must repeat exactly.
auto repeatable_json(const RunTable& t) {
  RunTable copy = t;
  copy.timing.processing = {};
  return cell::app::to_json(copy);
}

TEST_CASE("the same seed gives the same table and the same verdicts") {
  SimRunOptions o = short_run(400.0, 8, 5);
  o.product = "gear";
  const auto a = cell::app::run_simulated_line(o, false);
  const auto b = cell::app::run_simulated_line(o, false);
  CHECK(repeatable_json(sum_tables(a.tables)) == repeatable_json(sum_tables(b.tables)));
  REQUIRE(a.verdicts.size() == b.verdicts.size());
  for (std::size_t i = 0; i < a.verdicts.size(); ++i) {
    CHECK(a.verdicts[i].event.belt_u_mm == b.verdicts[i].event.belt_u_mm);
    CHECK(a.verdicts[i].event.score == b.verdicts[i].event.score);
  }
  o.seed = 6;
  const auto c = cell::app::run_simulated_line(o, false);
  CHECK(repeatable_json(sum_tables(a.tables)) != repeatable_json(sum_tables(c.tables)));
}
