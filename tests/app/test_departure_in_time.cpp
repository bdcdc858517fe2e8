// A part that leaves the view unjudged is judged on its last view when the next frame will not show
// it: with frames far apart for the belt's speed (160 mm of belt each, where `cell run` would pick
// 10 Hz), waiting for the frame that no longer shows it let the part ride up to the arm before its
// reject was scheduled, and the arm struck it 9 to 17 mm behind its leading edge.
#include <doctest/doctest.h>

#include "short_run.hpp"

using cell::line::Reason;

TEST_CASE("a part that leaves unjudged between frames far apart is struck at its leading edge") {
  cell::app::SimRunOptions o = short_run("can", 20, 1);
  o.frame_rate_hz = 2.5;
  const auto r = cell::app::run_simulated_line(o, false);
  REQUIRE(r.tables.size() == 1);
  const auto& t = r.tables[0];
  int unjudged = 0;
  for (const auto& p : r.verdicts) {
    if (p.event.verdict.reason != Reason::not_inspected) continue;
    ++unjudged;
    INFO("part ", p.event.part_id);
    CHECK(p.event.reject_scheduled);
  }
  CHECK(unjudged >= 3);
  CHECK(t.truth->escapes == 0);
  CHECK(t.arm->strikes_on_wrong_part == 0);
  CHECK(t.arm->rejected_not_struck == 0);
  CHECK(t.arm->error_max_mm < 1.0);
}
