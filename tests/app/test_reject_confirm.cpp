// Reject confirmation in the running cell: every pulse expects the arm's confirmation sensor
// within the window. The simulated arm can be jammed (the output is driven, the arm does not
// move), so the sensor sees nothing and the cell counts it and latches the confirm fault.
#include <doctest/doctest.h>

#include "short_run.hpp"

using cell::line::CellLoop;
using cell::app::SimRunOptions;

TEST_CASE("without a jam every fired reject is confirmed and no fault is raised") {
  SimRunOptions o = short_run("gear", 16, 21);
  bool saw_fault = false;
  o.each_cycle = [&](CellLoop& loop) { saw_fault = saw_fault || loop.faults().reject_confirm; };
  const auto r = cell::app::run_simulated_line(o, false);
  REQUIRE(r.tables.size() == 1);
  const auto& c = r.tables[0].counters;
  REQUIRE(c.rejects_fired > 0);
  CHECK(c.rejects_fired == c.rejected);
  CHECK(c.rejects_confirmed == c.rejects_fired);
  CHECK(c.rejects_unconfirmed == 0);
  CHECK_FALSE(saw_fault);
}

TEST_CASE("an arm jammed for 3 pulses gives 3 missing confirmations, latches the fault until cleared") {
  constexpr std::uint64_t jammed = 3;
  SimRunOptions o = short_run("gear", 24, 22);
  o.faults.arm_jammed_from_pulse = 2;
  o.faults.arm_jammed_pulses = jammed;
  bool saw_fault = false, cleared = false, faulted_after_clear = false;
  std::uint64_t confirmed_at_clear = 0, confirmed_after_clear = 0;
  o.each_cycle = [&](CellLoop& loop) {
    const auto c = loop.counters();
    const bool fault = loop.faults().reject_confirm;
    saw_fault = saw_fault || fault;
    if (cleared) {
      faulted_after_clear = faulted_after_clear || fault;
      confirmed_after_clear = c.rejects_confirmed - confirmed_at_clear;
    } else if (fault && c.rejects_unconfirmed == jammed) {
      loop.clear_faults();  // what the PLC's clear-fault bit does
      cleared = true;
      confirmed_at_clear = c.rejects_confirmed;
      CHECK_FALSE(loop.faults().reject_confirm);
    }
  };
  const auto r = cell::app::run_simulated_line(o, false);
  REQUIRE(r.tables.size() == 1);
  const auto& t = r.tables[0];
  const auto& c = t.counters;
  REQUIRE(c.rejects_fired >= jammed + 3);  // pulses before, during and after the jam
  CHECK(c.rejects_fired == c.rejected);
  CHECK(c.rejects_unconfirmed == jammed);
  CHECK(c.rejects_confirmed == c.rejects_fired - jammed);
  CHECK(t.arm->rejected_not_struck == jammed);  // the jammed arm really did not move
  CHECK(saw_fault);
  CHECK(cleared);
  CHECK_FALSE(faulted_after_clear);  // the freed arm is confirmed again: the fault stays clear
  CHECK(confirmed_after_clear > 0);
}

TEST_CASE("rejects inhibited by the PLC are counted, not fired, and no confirmation is expected for them") {
  SimRunOptions o = short_run("gear", 16, 23);
  o.each_cycle = [](CellLoop& loop) { loop.set_reject_inhibit(true); };
  const auto r = cell::app::run_simulated_line(o, false);
  REQUIRE(r.tables.size() == 1);
  const auto& t = r.tables[0];
  REQUIRE(t.counters.rejected > 0);
  // The first frame's cycle runs before the first inhibit; no reject is due that early.
  CHECK(t.counters.rejects_inhibited == t.counters.rejected);
  CHECK(t.counters.rejects_fired == 0);
  CHECK(t.counters.rejects_unconfirmed == 0);
  CHECK(t.arm->strikes == 0);
}
