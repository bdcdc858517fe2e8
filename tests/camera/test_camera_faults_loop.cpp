// The simulator's camera told to fall silent, drop frames or send incomplete ones (SimFaults), in a
// simulated run of the whole cell (run_simulated_line, virtual time) with the PLC's map served on
// loopback and read by libmodbus every cycle. Each fault long enough to stop the frames puts the cell
// in its safe state (status bit 13; every verdict meanwhile a reject), shows the fault code and its
// count on the map, and clears when frames flow again and the belt has moved the hold; a fault too
// short to matter is only counted. Nothing defective passes: every defective part is rejected.
#include <doctest/doctest.h>

#include <cstdint>
#include <string>
#include <vector>

#include "../app/short_run.hpp"
#include "plc_reader.hpp"

using namespace camera_tests;
using cell::app::RunResult;
using cell::app::SimRunOptions;
using plc_io::FaultCode;
using plc_io::StatusBit;
namespace sim = cell::sim;

namespace {

// Gears at 100 mm/s, 10 frames/s: a view (213 mm) every 2.1 s, the stretch where a part is wholly
// in view past the trigger about 145 mm. Faults start at frame 40, with parts in view.
SimRunOptions faulty_run(const sim::SimFaults& faults) {
  SimRunOptions o = short_run("gear", 14, 5);
  o.speed_mm_s = 100.0;
  o.frame_rate_hz = 10.0;
  o.faults = faults;
  o.modbus_port = free_port();
  return o;
}

// What the PLC saw, cycle by cycle, and which verdicts the cell gave while in its safe state.
struct Seen {
  bool safe = false, camera_code = false, frames_code = false, belt_code = false, clear_at_end = false;
  std::uint32_t camera_count = 0, frames_count = 0, belt_count = 0;
  std::vector<std::uint64_t> safe_verdicts;  // sequence numbers
};

struct Outcome {
  RunResult run;
  Seen seen;
};

Outcome run_observed(SimRunOptions o) {
  PlcReader plc(o.modbus_port);
  Seen seen;
  std::uint64_t parts_before = 0;
  o.each_cycle = [&](cell::line::CellLoop& loop) {
    const std::uint64_t parts = loop.counters().parts;
    const bool safe = loop.in_safe_state();
    if (safe)
      for (std::uint64_t s = parts_before + 1; s <= parts; ++s) seen.safe_verdicts.push_back(s);
    parts_before = parts;
    const auto r = plc.read();
    REQUIRE(r.has_value());
    CHECK(has_status(*r, StatusBit::safe_state) == safe);  // the map shows the loop's state
    seen.safe = seen.safe || safe;
    seen.camera_code = seen.camera_code || fault_active(*r, FaultCode::camera);
    seen.frames_code = seen.frames_code || fault_active(*r, FaultCode::frames_dropped);
    seen.belt_code = seen.belt_code || fault_active(*r, FaultCode::belt);
    if (fault_active(*r, FaultCode::belt)) CHECK(loop.faults().belt);
    seen.belt_count = fault_count(*r, FaultCode::belt);
    if (fault_active(*r, FaultCode::camera)) CHECK((*r)[reg::fault_code] == static_cast<std::uint16_t>(FaultCode::camera));
    seen.camera_count = fault_count(*r, FaultCode::camera);
    seen.frames_count = fault_count(*r, FaultCode::frames_dropped);
    seen.clear_at_end = seen.safe && !safe && (*r)[reg::fault_code] == 0;
  };
  Outcome out{cell::app::run_simulated_line(o, false), seen};
  REQUIRE(out.run.tables.size() == 1);
  return out;
}

// Nothing defective passes: every defective part has a verdict, and it is a reject.
void check_no_defective_part_passes(const RunResult& run) {
  const auto& truth = *run.tables[0].truth;
  CHECK(truth.escapes == 0);
  CHECK(truth.never_judged == 0);
  CHECK(truth.defective_on_belt > 0);
  std::uint64_t defective_rejected = 0;
  for (const auto& v : run.verdicts)
    if (v.part && !v.part->good && !v.event.verdict.accept) ++defective_rejected;
  CHECK(defective_rejected == truth.defective_on_belt);
}

// Every verdict given while the cell was in its safe state is a reject (a part that would have been
// accepted is rejected as not inspected), and there were some.
void check_safe_verdicts_rejected(const Outcome& o, bool some = true) {
  if (some) REQUIRE_FALSE(o.seen.safe_verdicts.empty());
  for (const std::uint64_t s : o.seen.safe_verdicts) {
    CAPTURE(s);
    bool found = false;
    for (const auto& v : o.run.verdicts) {
      if (v.event.sequence != s) continue;
      found = true;
      CHECK_FALSE(v.event.verdict.accept);
    }
    CHECK(found);
  }
}

}  // namespace

TEST_CASE("a_silent_camera_puts_the_cell_in_its_safe_state_with_code_4_and_it_clears_when_frames_flow") {
  sim::SimFaults f;
  f.camera_silent_from_frame = 40;
  f.camera_silent_frames = 6;  // 0.6 s, 60 mm of belt: twice the watchdog (three frame periods)
  const Outcome o = run_observed(faulty_run(f));
  const auto& c = o.run.tables[0].counters;
  CHECK(c.camera_faults == 1);
  CHECK(c.frames_corrupt == 0);
  CHECK(o.seen.safe);
  CHECK(o.seen.camera_code);
  CHECK(o.seen.camera_count == 1);
  CHECK(o.seen.clear_at_end);
  CHECK(c.safe_state_rejects + c.rejected_by_reason[static_cast<std::size_t>(cell::line::Reason::not_inspected)] > 0);
  check_safe_verdicts_rejected(o);
  check_no_defective_part_passes(o.run);
}

TEST_CASE("a_camera_silent_for_less_than_its_watchdog_is_no_fault") {
  sim::SimFaults f;
  f.camera_silent_from_frame = 40;
  f.camera_silent_frames = 2;  // the third period brings a frame
  const Outcome o = run_observed(faulty_run(f));
  CHECK(o.run.tables[0].counters.camera_faults == 0);
  CHECK_FALSE(o.seen.safe);
  CHECK_FALSE(o.seen.camera_code);
  check_no_defective_part_passes(o.run);
  CHECK(o.run.tables[0].all_right());
}

TEST_CASE("incomplete_frames_are_dropped_and_counted_and_a_run_of_them_is_a_camera_fault") {
  sim::SimFaults f;
  f.camera_corrupt_from_frame = 40;
  f.camera_corrupt_frames = 1;
  {
    const Outcome o = run_observed(faulty_run(f));
    const auto& c = o.run.tables[0].counters;
    CHECK(c.frames_corrupt == 1);
    CHECK(c.frames_dropped == 0);  // its sequence number is the corrupt frame's, not a gap
    CHECK(c.camera_faults == 0);
    CHECK(o.seen.camera_count == 1);  // code 4 counts the incomplete frame...
    CHECK_FALSE(o.seen.camera_code);  // ...but one is no fault
    CHECK_FALSE(o.seen.safe);
    CHECK(o.run.tables[0].all_right());
  }
  f.camera_corrupt_frames = 8;
  const Outcome o = run_observed(faulty_run(f));
  const auto& c = o.run.tables[0].counters;
  CHECK(c.frames_corrupt == 8);
  CHECK(c.frames_dropped == 0);
  CHECK(c.camera_faults == 1);
  CHECK(o.seen.camera_code);
  CHECK(o.seen.camera_count == 1 + 8);  // the episode and the frames
  CHECK(o.seen.safe);
  CHECK(o.seen.clear_at_end);
  check_safe_verdicts_rejected(o);
  check_no_defective_part_passes(o.run);
}

TEST_CASE("camera_sequence_gaps_count_as_dropped_frames_and_raise_code_5_where_a_part_could_be_missed") {
  sim::SimFaults f;
  f.camera_drop_from_frame = 40;
  f.camera_dropped_frames = 2;  // 20 mm of belt: every part is still seen wholly past the trigger
  {
    const Outcome o = run_observed(faulty_run(f));
    const auto& c = o.run.tables[0].counters;
    CHECK(c.frames_dropped == 2);
    CHECK(o.seen.frames_count == 2);
    CHECK(c.timing_faults == 0);
    CHECK_FALSE(o.seen.frames_code);
    CHECK_FALSE(o.seen.safe);
    CHECK(o.run.tables[0].all_right());
  }
  f.camera_dropped_frames = 16;  // 160 mm: more than the stretch where a part is wholly in view
  const Outcome o = run_observed(faulty_run(f));
  const auto& c = o.run.tables[0].counters;
  CHECK(c.frames_dropped == 16);
  CHECK(o.seen.frames_count == 16);
  CHECK(c.timing_faults == 1);
  CHECK(o.seen.frames_code);
  CHECK(c.camera_faults == 1);  // 1.7 s without a frame is a silence too
  CHECK(o.seen.camera_code);
  CHECK(o.seen.safe);
  check_safe_verdicts_rejected(o);
  check_no_defective_part_passes(o.run);
}

TEST_CASE("a_belt_that_cannot_answer_is_the_belt_fault_code_6_and_the_safe_state_while_it_lasts") {
  sim::SimFaults f;
  f.belt_fail_from_s = 3.95;  // frames 40, 41 and 42 (4.0 .. 4.2 s) cannot be placed on the belt
  f.belt_fail_for_s = 0.3;
  const Outcome o = run_observed(faulty_run(f));
  const auto& c = o.run.tables[0].counters;
  CHECK(c.belt_faults == 3);
  CHECK(c.frames_dropped == 3);  // not inspected: no travel to place them at
  CHECK(o.seen.belt_code);
  CHECK(o.seen.belt_count == 3);
  CHECK(o.seen.safe);
  CHECK(o.seen.clear_at_end);
  CHECK(c.camera_faults == 0);
  check_safe_verdicts_rejected(o, false);
  check_no_defective_part_passes(o.run);
}
