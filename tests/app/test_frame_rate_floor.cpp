// `cell run` refuses a frame rate that cannot show every part whole once where it is inspected: at
// 400 mm/s, 3.3 Hz frames left about one can in six uninspected (rejected as not_inspected, good or
// not) and some seen too few times to be judged at all.
#include <doctest/doctest.h>

#include "short_run.hpp"

using cell::line::Reason;

TEST_CASE("the frame rate floor lies between a rate that leaves cans uninspected and one that does not") {
  cell::app::SimRunOptions o = short_run("can", 20, 1);
  const double floor_hz = cell::app::min_whole_view_frame_rate_hz(o);
  CHECK(floor_hz > 3.3);
  CHECK(floor_hz <= 4.0);
  // Gears are shorter: more of the view shows them whole.
  o.product = "gear";
  CHECK(cell::app::min_whole_view_frame_rate_hz(o) < floor_hz);
  o.product = "both";
  CHECK(cell::app::min_whole_view_frame_rate_hz(o) == doctest::Approx(floor_hz));
}

TEST_CASE("at the frame rate floor every good can is inspected") {
  cell::app::SimRunOptions o = short_run("can", 20, 1);
  o.frame_rate_hz = cell::app::min_whole_view_frame_rate_hz(o);
  const auto r = cell::app::run_simulated_line(o, false);
  REQUIRE(r.tables.size() == 1);
  for (const auto& p : r.verdicts) {
    INFO("part ", p.event.part_id);
    REQUIRE(p.part);
    // A label-less can's blob is shorter than the can (its bare ends fade into the belt), so the
    // views that show it whole are fewer: it may leave uninspected, and is rejected all the same.
    if (!!p.part->good) CHECK(p.event.verdict.reason != Reason::not_inspected);
  }
  CHECK(r.tables[0].truth->never_judged == 0);
  CHECK(r.tables[0].truth->escapes == 0);
  CHECK(r.tables[0].truth->false_rejects == 0);
}
