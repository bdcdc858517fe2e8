// A part that leaves the view unjudged is rejected as not_inspected, and the arm must still meet
// its leading edge: the cell measures that edge with the inspection's caliper on every view while
// the part is not judged, instead of guessing it from the tracked centre and the recipe's length.
#include <doctest/doctest.h>

#include <cmath>

#include "short_run.hpp"

using cell::line::Reason;

TEST_CASE("a part never seen where it could be inspected is struck at its leading edge") {
  // Frames far apart for the belt's speed (133 mm of belt each, where `cell run` would pick 11 Hz):
  // some cans are seen entering the view, then next when they are past the point where they can be
  // inspected.
  cell::app::SimRunOptions o = short_run("can", 20, 3);
  o.frame_rate_hz = 3.0;
  const auto r = cell::app::run_simulated_line(o, false);
  REQUIRE(r.tables.size() == 1);
  const auto& t = r.tables[0];
  int unjudged = 0;
  for (const auto& p : r.verdicts) {
    if (p.event.verdict.reason != Reason::not_inspected) continue;
    ++unjudged;
    REQUIRE(p.part);
    INFO("part ", p.event.part_id, ", truth ", p.part->index);
    CHECK(p.event.reject_scheduled);
    // Centre plus half the recipe's length put these cans' edges 1 to 3 mm short.
    CHECK(std::abs(p.event.lead_u_mm - (p.part->u_mm + p.part->length_mm / 2.0)) < 1.0);
  }
  CHECK(unjudged >= 2);
  CHECK(t.truth->never_judged == 0);
  CHECK(t.arm->strikes_on_wrong_part == 0);
  CHECK(t.arm->rejected_not_struck == 0);
  // Every strike, on inspected and unjudged parts alike, within 1 mm of the part's edge.
  CHECK(t.arm->error_max_mm < 1.0);
}
