// Rejects are placed by belt travel read from the encoder at fire time, not by a time computed at
// inspection: a belt that stops for a second and then runs at half speed, with rejects pending
// between the camera and the arm, still gets every strike on its part within the error bounds of
// the constant-speed runs (tests/e2e/test_sim_line.cpp).
#include <doctest/doctest.h>

#include <algorithm>

#include "short_run.hpp"

namespace {

constexpr double kStopAtS = 1.5, kRestartAtS = 2.5;
constexpr double kFrameRateHz = 12.0;

cell::app::SimRunOptions profiled_run(const std::string& product, std::uint64_t seed) {
  cell::app::SimRunOptions o = short_run(product, 16, seed, 0.4);
  o.speed_changes = {{kStopAtS, 0.0}, {kRestartAtS, o.speed_mm_s / 2.0}};
  o.frame_rate_hz = kFrameRateHz;  // at least the auto rate of both products at this speed
  return o;
}

void check_strikes_on_parts(const cell::app::RunTable& t) {
  INFO("product ", t.label);
  CHECK(t.counters.parts == t.truth->parts_on_belt);
  CHECK(t.truth->escapes == 0);
  CHECK(t.truth->false_rejects == 0);
  CHECK(t.truth->never_judged == 0);
  REQUIRE(t.counters.rejected > 0);
  CHECK(t.counters.rejects_fired == t.counters.rejected);
  CHECK(t.counters.rejects_confirmed == t.counters.rejects_fired);
  CHECK(t.arm->strikes == t.counters.rejected);
  CHECK(t.arm->strikes_on_wrong_part == 0);
  CHECK(t.arm->rejected_not_struck == 0);
  // The bounds of test_sim_line's constant-speed runs: a stop and a speed change cost nothing.
  CHECK(t.arm->error_mean_mm < 0.5);
  CHECK(t.arm->error_max_mm < 1.0);
}

}  // namespace

TEST_CASE("a belt stop and a speed change between inspection and the arm do not move the strike point") {
  for (const char* product : {"gear", "can"}) {
    auto o = profiled_run(product, 41);
    // Rejects are waiting between the camera and the arm while the belt stands still.
    std::size_t pending_while_stopped = 0;
    o.each_cycle = [&](cell::line::CellLoop& loop) {
      const double t_s = static_cast<double>(loop.counters().frames) / kFrameRateHz;
      if (t_s > kStopAtS + 0.1 && t_s < kRestartAtS - 0.1)
        pending_while_stopped = std::max(pending_while_stopped, loop.pending_rejects());
    };
    const auto r = cell::app::run_simulated_line(o, false);
    REQUIRE(r.tables.size() == 1);
    CHECK(r.tables[0].frame_rate_hz == kFrameRateHz);
    CHECK(pending_while_stopped > 0);
    check_strikes_on_parts(r.tables[0]);
  }
}
