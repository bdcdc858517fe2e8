// A can without its label shows the detector only its middle: the bare ends fade into the belt, so
// its blob is shorter than the part. Seen once or twice (frames far apart for the belt's speed),
// such a blob near the image's downstream edge looked whole while the can ran out of the image, and
// the caliper, reading the can's bare end as belt, put its leading edge 14 to 20 mm short. The cell
// now looks for the edge as far as the part may reach past its blob, measures it only where that
// reach is in view before the next part, and judges a located part only on a view that holds it.
#include <doctest/doctest.h>

#include <cmath>

#include "short_run.hpp"

using cell::line::Reason;

namespace {

void check_struck_at_edges(double fps, std::uint64_t seed) {
  cell::app::SimRunOptions o = short_run("can", 20, seed);
  o.frame_rate_hz = fps;
  const auto r = cell::app::run_simulated_line(o, false);
  REQUIRE(r.tables.size() == 1);
  const auto& t = r.tables[0];
  int bare = 0;
  for (const auto& p : r.verdicts) {
    if (p.part && p.part->label.ends_with(cell::sim::to_string(cell::sim::Defect::can_missing_label))) ++bare;
  }
  INFO(fps, " Hz, seed ", seed);
  CHECK(bare >= 2);
  CHECK(t.truth->escapes == 0);
  CHECK(t.truth->never_judged == 0);
  CHECK(t.arm->strikes_on_wrong_part == 0);
  CHECK(t.arm->rejected_not_struck == 0);
  // Every strike within 1 mm of the struck part's leading edge (as the simulated arm meets it).
  CHECK(t.arm->error_max_mm < 1.0);
}

}  // namespace

TEST_CASE("a label-less can seen on a view the image cuts is struck at its leading edge") {
  // 121 mm of belt between frames: a bare can (truth index 4) is located on a view that cuts it.
  check_struck_at_edges(3.3, 3);
}

TEST_CASE("a label-less can that leaves unjudged is struck at its leading edge") {
  // 133 mm of belt between frames: a bare can (truth index 18) is seen only upstream of the
  // inspection zone and on a view the image cuts.
  check_struck_at_edges(3.0, 1);
}
