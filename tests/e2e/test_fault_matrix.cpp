// The fault-injection matrix: the simulated line through the composition root (run_line), one fault
// injected at a time by the twins' named switches (sim::SimFaults) or by the PLC itself, and a PLC
// (libmodbus's client on loopback) reading the whole map after every frame. For every fault:
//   - no defective part is accepted (the simulator's truth: 0 escapes), and every part is judged;
//   - the fault's code is on the map (fault_bits) within three frame periods of the fault (a lost
//     part's: of the loop counting it, when its track leaves the view, the first it can know);
//   - its counter (count_fault_N) is raised;
//   - once the fault clears (by itself, or by the PLC's clear-fault handshake for a latched one)
//     the code goes off and normal work resumes: good parts are accepted again.
// Each row prints its measured figures (MESSAGE), the note's table.
#include <doctest/doctest.h>
#include <sys/resource.h>

#include <array>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <thread>

#include "../app/plc_client.hpp"
#include "../app/short_run.hpp"
#include "cell/line/cell_loop.hpp"

namespace {

namespace reg = plc_io::reg;
using cell::app::SimRunOptions;
using plc_io::bit;
using plc_io::ControlBit;
using plc_io::FaultCode;
using test_plc::Plc;
using test_plc::Registers;

// 40 mm of belt per frame at 400 mm/s: a gear is wholly in view over 145 mm past the trigger, so
// three frames lost in a row (160 mm between two frames processed) may hide a part.
constexpr double kFps = 10.0;
constexpr int kWithinPeriods = 3;

// Passes frames through, remembering where the run is in frame periods: the sequence of the last
// frame grabbed, plus one for every grab since that gave none (a silent camera's periods).
class FrameTap final : public cell::camera::Camera {
 public:
  FrameTap(std::unique_ptr<cell::camera::Camera> inner, double* period_now) : inner_(std::move(inner)), now_(period_now) {}
  std::string name() const override { return inner_->name(); }
  plc_io::IoStatus open() override { return inner_->open(); }
  void close() override { inner_->close(); }
  cell::camera::CameraInfo info() const override { return inner_->info(); }
  bool at_end() const override { return inner_->at_end(); }
  plc_io::IoStatus grab(cell::camera::Frame& out, plc_io::TimeNs timeout) override {
    const plc_io::IoStatus st = inner_->grab(out, timeout);
    if (st.ok()) *now_ = static_cast<double>(out.sequence);
    else if (st.code != plc_io::IoCode::end_of_stream) *now_ += 1.0;
    return st;
  }

 private:
  std::unique_ptr<cell::camera::Camera> inner_;
  double* now_;
};

// One row's run, as the PLC saw it.
struct Seen {
  bool connected = false;
  std::optional<double> fault_at;     // frame period the fault began (set by the row)
  std::optional<double> shown_at;     // first period the code was on the map at or after it
  std::optional<double> cleared_at;   // first period it was off again after that
  std::uint32_t count = 0;            // count_fault_N at the end
  std::uint64_t accepted_at_clear = 0;
  std::uint64_t accepted_at_end = 0;
  double period = 0.0;                // where the run is (FrameTap)
};

// The PLC's clear-fault handshake: set bit 3, wait for its ack, clear it.
struct ClearFault {
  enum class Step { idle, asked, done } step = Step::idle;
  void start() {
    if (step == Step::idle) step = Step::asked;
  }
  // Asks again after a clear that did not hold: a fault that latched again after the clear (a
  // write still failing that was under way when the room came back) is cleared again, as a PLC's
  // operator presses clear again.
  void again() {
    if (step == Step::done) step = Step::asked;
  }
  void cycle(Plc& plc, const Registers& r) {
    if (step == Step::asked) {
      plc.control(bit(ControlBit::clear_fault));
      if (r[reg::ack] & bit(ControlBit::clear_fault)) {
        plc.control(0);
        step = Step::done;
      }
    }
  }
};

using RowStep = std::function<void(cell::line::CellLoop&, Plc&, const Registers&, Seen&)>;

SimRunOptions row_run(std::uint64_t seed, int parts = 24) {
  SimRunOptions o = short_run("gear", parts, seed, 0.4);
  o.frame_rate_hz = kFps;
  o.modbus_port = free_port();
  return o;
}

// Runs `o` with the PLC reading the map after every frame, watching fault `code`; `step` injects
// and clears the fault and plays the PLC's part.
cell::app::RunResult run_row(SimRunOptions o, FaultCode code, Seen& seen, const RowStep& step) {
  Plc plc(o.modbus_port);
  o.wrap_camera = [&seen](std::unique_ptr<cell::camera::Camera> cam, const cell::sim::Line*) -> std::unique_ptr<cell::camera::Camera> {
    return std::make_unique<FrameTap>(std::move(cam), &seen.period);
  };
  o.each_cycle = [&](cell::line::CellLoop& loop) {
    if (!seen.connected) seen.connected = plc.connect();  // the server is up once the run has started
    if (!seen.connected) return;
    const Registers r = plc.read();
    step(loop, plc, r, seen);  // the row injects, notes when its fault began, plays the PLC
    const bool on = code != FaultCode::none && test_plc::fault_active(r, code);
    if (seen.fault_at && !seen.shown_at && on) seen.shown_at = seen.period;
    if (seen.shown_at && !seen.cleared_at && !on) {
      seen.cleared_at = seen.period;
      seen.accepted_at_clear = loop.counters().accepted;
    }
    if (code != FaultCode::none) seen.count = test_plc::fault_count(r, code);
    seen.accepted_at_end = loop.counters().accepted;
  };
  return cell::app::run_simulated_line(o, false);
}

void report(const char* fault, FaultCode code, const Seen& s) {
  const double shown = s.shown_at && s.fault_at ? *s.shown_at - *s.fault_at : -1.0;
  const double cleared = s.cleared_at && s.fault_at ? *s.cleared_at - *s.fault_at : -1.0;
  MESSAGE("fault matrix | " << std::string(fault) << " | code " << static_cast<int>(code) << " | shown after " << shown
                            << " frame periods | count " << s.count << " | cleared after " << cleared << " periods");
}

// What every row must show.
void check_row(const cell::app::RunResult& run, const Seen& s) {
  REQUIRE(s.connected);
  REQUIRE(run.tables.size() == 1);
  const auto& t = run.tables[0];
  CHECK(t.truth->escapes == 0);  // no defective part accepted
  CHECK(t.truth->never_judged == 0);
  CHECK(t.counters.parts == t.truth->parts_on_belt);
  REQUIRE(s.fault_at.has_value());
  REQUIRE(s.shown_at.has_value());
  CHECK(*s.shown_at - *s.fault_at <= kWithinPeriods);
  CHECK(s.count > 0);
  REQUIRE(s.cleared_at.has_value());
  CHECK(s.accepted_at_end > s.accepted_at_clear);  // good parts accepted again after it cleared
  MESSAGE("arm: strikes " << t.arm->strikes << ", on a wrong part " << t.arm->strikes_on_wrong_part
                           << ", rejected not struck " << t.arm->rejected_not_struck << ", too late " << t.counters.rejects_too_late);
}

}  // namespace

TEST_CASE("fault matrix: frames dropped between acquisition and processing") {
  SimRunOptions o = row_run(61);
  // Three frames lost: the belt moves 160 mm between the frames processed, more than the stretch
  // where every gear is wholly in view. The fault counts from the first frame lost.
  o.faults.camera_drop_from_frame = 20;
  o.faults.camera_dropped_frames = 3;
  Seen s;
  const auto run = run_row(o, FaultCode::frames_dropped, s, [&](cell::line::CellLoop&, Plc&, const Registers&, Seen& seen) {
    if (!seen.fault_at && seen.period >= 20) seen.fault_at = 20.0;
  });
  report("frames dropped", FaultCode::frames_dropped, s);
  check_row(run, s);
  CHECK(run.tables[0].counters.frames_dropped == 3);
  // Not checked here: where the arm struck. Under virtual time one thread steps acquisition and
  // actuation, so a pulse due inside the gap goes out when the frame after it is grabbed (late);
  // on the wall clock the actuation thread fires it on time whatever the camera does.
}

TEST_CASE("fault matrix: the reject output's link is down") {
  SimRunOptions o = row_run(62);
  o.faults.output_down_from_pulse = 2;
  o.faults.output_down_pulses = 2;
  Seen s;
  ClearFault clear;
  const auto run = run_row(o, FaultCode::reject_output, s, [&](cell::line::CellLoop& loop, Plc& plc, const Registers& r, Seen& seen) {
    const auto c = loop.counters();
    if (!seen.fault_at && c.reject_output_faults > 0) seen.fault_at = seen.period;
    // The link is back once a pulse went out after the refused ones: the PLC clears the latch.
    if (c.reject_output_faults == 2 && c.rejects_fired > 1) clear.start();
    clear.cycle(plc, r);
  });
  report("output link down", FaultCode::reject_output, s);
  check_row(run, s);
  CHECK(run.tables[0].counters.reject_output_faults == 2);
}

TEST_CASE("fault matrix: the reject confirmation is missing") {
  SimRunOptions o = row_run(63);
  o.faults.confirm_lost_from_strike = 2;
  o.faults.confirm_lost_strikes = 1;
  Seen s;
  ClearFault clear;
  const auto run = run_row(o, FaultCode::reject_confirm, s, [&](cell::line::CellLoop& loop, Plc& plc, const Registers& r, Seen& seen) {
    const auto c = loop.counters();
    if (!seen.fault_at && c.rejects_fired >= 2) seen.fault_at = seen.period;  // the pulse whose strike goes unseen
    if (c.rejects_unconfirmed > 0 && c.rejects_confirmed > 1) clear.start();
    clear.cycle(plc, r);
  });
  report("confirmation missing", FaultCode::reject_confirm, s);
  check_row(run, s);
  CHECK(run.tables[0].counters.rejects_unconfirmed == 1);
  CHECK(run.tables[0].arm->rejected_not_struck == 0);  // the arm did strike: only the sensor was blind
}

TEST_CASE("fault matrix: the database is full") {
  const std::filesystem::path db =
      std::filesystem::temp_directory_path() / ("cell-fault-matrix-" + std::to_string(::getpid()) + ".db");
  std::filesystem::remove(db);
  SimRunOptions o = row_run(64);
  o.db_path = db.string();
  // The file size limit stands in for a full disk: every write past one byte fails (EFBIG).
  std::signal(SIGXFSZ, SIG_IGN);
  rlimit before{};
  REQUIRE(getrlimit(RLIMIT_FSIZE, &before) == 0);
  Seen s;
  ClearFault clear;
  bool full = false, freed = false;
  const auto run = run_row(o, FaultCode::record, s, [&](cell::line::CellLoop& loop, Plc& plc, const Registers& r, Seen& seen) {
    const auto c = loop.counters();
    if (!full && seen.period >= 15) {
      rlimit small = before;
      small.rlim_cur = 1;
      REQUIRE(setrlimit(RLIMIT_FSIZE, &small) == 0);
      full = true;
    }
    // The fault begins with the first verdict that cannot be written.
    if (!seen.fault_at && c.record_faults > 0) seen.fault_at = seen.period;
    if (full && !freed && c.record_faults >= 2) {
      REQUIRE(setrlimit(RLIMIT_FSIZE, &before) == 0);
      freed = true;
      clear.start();  // room again: the PLC clears the latch
    }
    // Under a sanitizer the writer is slow: a batch that began before the room came back can fail
    // after the clear and latch the fault again (record_faults 6, the latch never seen clear).
    if (freed && test_plc::fault_active(r, FaultCode::record)) clear.again();
    clear.cycle(plc, r);
  });
  setrlimit(RLIMIT_FSIZE, &before);
  report("database full", FaultCode::record, s);
  check_row(run, s);
  CHECK(freed);
  CHECK(run.tables[0].counters.record_faults >= 2);
  CHECK(run.tables[0].counters.rejects_fired == run.tables[0].counters.rejected);  // rejects owed still fired
  std::filesystem::remove(db);
  std::filesystem::remove(db.string() + "-wal");
  std::filesystem::remove(db.string() + "-shm");
}

TEST_CASE("fault matrix: the PLC's heartbeat stops") {
  SimRunOptions o = row_run(65, 32);
  o.plc_watchdog_ms = 100;
  Seen s;
  using clock = std::chrono::steady_clock;
  std::optional<clock::time_point> last_beat;
  std::uint16_t beat = 0;
  int cycle = 0;
  const auto run = run_row(o, FaultCode::plc_watchdog, s, [&](cell::line::CellLoop&, Plc& plc, const Registers&, Seen& seen) {
    ++cycle;
    // A PLC scan of 20 ms per frame, so the watchdog's wall time passes while the line runs.
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    const bool beating = cycle < 25 || seen.shown_at.has_value();
    if (beating) {
      plc.write(reg::plc_heartbeat, ++beat);
      last_beat = clock::now();
    } else if (!seen.fault_at && last_beat && clock::now() - *last_beat > std::chrono::milliseconds(100)) {
      seen.fault_at = seen.period;  // the watchdog's period has passed without a beat
    }
  });
  report("PLC heartbeat stops", FaultCode::plc_watchdog, s);
  check_row(run, s);
}

TEST_CASE("fault matrix: the PLC writes NaN and negative belt speeds") {
  SimRunOptions o = row_run(66);
  o.field_io.encoder = cell::app::EncoderKind::configured_speed;
  o.field_io.configured_speed_mm_s = o.speed_mm_s;  // the simulated belt's own speed
  Seen s;
  int nan_answer = -1, negative_answer = -1, good_answer = -1;
  float speed_after = 0.0f;
  std::uint32_t refused = 0;
  int cycle = 0;
  const auto run = run_row(o, FaultCode::none, s, [&](cell::line::CellLoop&, Plc& plc, const Registers& r, Seen&) {
    ++cycle;
    if (cycle == 10) nan_answer = plc.write_belt_speed(std::numeric_limits<float>::quiet_NaN());
    if (cycle == 11) negative_answer = plc.write_belt_speed(-400.0f);
    if (cycle == 12) good_answer = plc.write_belt_speed(static_cast<float>(o.speed_mm_s));
    if (cycle == 20) {
      speed_after = plc.f32_at(r, reg::belt_speed_mm_s);
      refused = test_plc::u32_at(r, reg::count_writes_refused);
    }
  });
  MESSAGE("fault matrix | PLC NaN / negative belt speed | no code: refused with exception " << nan_answer << " / "
                                                                                          << negative_answer << " | count_writes_refused "
                                                                                          << refused);
  REQUIRE(s.connected);
  const auto& t = run.tables[0];
  CHECK(nan_answer == MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE);
  CHECK(negative_answer == MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE);
  CHECK(good_answer == 0);
  CHECK(refused == 2);
  CHECK(speed_after == doctest::Approx(o.speed_mm_s));  // the travel was never poisoned
  CHECK(t.truth->escapes == 0);
  CHECK(t.truth->false_rejects == 0);
  CHECK(t.truth->never_judged == 0);
  CHECK(t.arm->rejected_not_struck == 0);
  MESSAGE("arm: strikes " << t.arm->strikes << ", on a wrong part " << t.arm->strikes_on_wrong_part
                           << ", rejected not struck " << t.arm->rejected_not_struck << ", too late " << t.counters.rejects_too_late);
}

TEST_CASE("fault matrix: a recipe-change storm") {
  SimRunOptions o = row_run(67, 32);
  o.recipe_change_interval_ms = 100;
  Seen s;
  int cycle = 0;
  int asked = 0;
  std::uint64_t switches_during = 0;
  std::chrono::steady_clock::time_point storm_start, storm_end;
  bool done_on_gear = false;
  const auto run = run_row(o, FaultCode::none, s, [&](cell::line::CellLoop& loop, Plc& plc, const Registers& r, Seen&) {
    ++cycle;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    // Frames 8..39: the PLC toggles execute-recipe-change every other frame, alternating the can
    // recipe (1) and the gear recipe (2), and ends on the gear's.
    if (cycle == 8) storm_start = std::chrono::steady_clock::now();
    if (cycle >= 8 && cycle < 40) {
      if (cycle % 2 == 0) {
        plc.write(reg::requested_recipe, static_cast<std::uint16_t>(cycle == 38 ? 2 : 1 + (cycle / 2) % 2));
        plc.control(bit(ControlBit::execute_recipe_change));
        ++asked;
      } else {
        plc.control(0);
      }
    }
    if (cycle == 40) {
      storm_end = std::chrono::steady_clock::now();
      switches_during = loop.counters().recipe_switches;
    }
    if (cycle > 40 && (r[reg::status] & bit(plc_io::StatusBit::recipe_change_done)) && r[reg::active_recipe] == 2)
      done_on_gear = true;
    // The recipe is prepared on a worker thread, in wall time, while this run is in virtual time:
    // on a slow build (sanitizers) the last preparation may outlast the run's frames. Give it
    // wall time (at most 100 ms a frame for the rest of the run) instead of ending first.
    if (cycle > 40 && !done_on_gear) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  });
  const double storm_s = std::chrono::duration<double>(storm_end - storm_start).count();
  const auto& t = run.tables[0];
  MESSAGE("fault matrix | recipe-change storm | no code: " << asked << " changes asked in " << storm_s << " s, "
                                                          << t.counters.recipe_switches << " applied");
  REQUIRE(s.connected);
  CHECK(asked == 16);
  // Rate-limited: at most one preparation per 100 ms (and one more already under way).
  CHECK(switches_during <= static_cast<std::uint64_t>(storm_s / 0.1) + 2);
  CHECK(t.counters.recipe_switches < static_cast<std::uint64_t>(asked));
  CHECK(done_on_gear);  // the last request won, and the PLC saw it done
  CHECK(t.truth->escapes == 0);
  CHECK(t.truth->never_judged == 0);
  CHECK(s.accepted_at_end > 0);
}

// The camera and belt faults (codes 4 and 6).
TEST_CASE("fault matrix: the camera is silent") {
  SimRunOptions o = row_run(68);
  o.faults.camera_silent_from_frame = 20;
  o.faults.camera_silent_frames = 3;
  Seen s;
  const auto run = run_row(o, FaultCode::camera, s, [&](cell::line::CellLoop&, Plc&, const Registers&, Seen& seen) {
    if (!seen.fault_at && seen.period >= 20) seen.fault_at = 20.0;
  });
  report("camera silent", FaultCode::camera, s);
  check_row(run, s);
}

TEST_CASE("fault matrix: belt reads fail") {
  SimRunOptions o = row_run(69);
  o.faults.belt_fail_from_s = 20 / kFps;
  o.faults.belt_fail_for_s = 3 / kFps;
  Seen s;
  const auto run = run_row(o, FaultCode::belt, s, [&](cell::line::CellLoop&, Plc&, const Registers&, Seen& seen) {
    if (!seen.fault_at && seen.period >= 20) seen.fault_at = 20.0;
  });
  report("belt read failing", FaultCode::belt, s);
  check_row(run, s);
}

namespace {

// What the PLC's counters held when a fault began, and whether any of them ever went back:
// nothing already counted may be lost through the fault (the counters only grow, and none is reset
// in these rows).
struct Kept {
  static constexpr std::array<std::uint16_t, 4> kCounters = {reg::count_total, reg::count_accepts, reg::count_rejects,
                                                            reg::count_rejects_fired};
  std::array<std::uint32_t, 4> last{};
  std::optional<std::array<std::uint32_t, 4>> at_fault;
  bool went_back = false;
  bool safe_state_seen = false;  // status bit 13 while the fault's code was on
  bool on = false;               // the code, at the last snapshot
  std::uint64_t accepted_at_last_clear = 0;  // when the code last went off
  double last_clear_period = -1.0;
  void cycle(const Registers& r, const Seen& seen, FaultCode code, std::uint64_t accepted) {
    const bool now_on = test_plc::fault_active(r, code);
    if (on && !now_on) {
      accepted_at_last_clear = accepted;
      last_clear_period = seen.period;
    }
    on = now_on;
    for (std::size_t i = 0; i < kCounters.size(); ++i) {
      const std::uint32_t v = test_plc::u32_at(r, kCounters[i]);
      if (v < last[i]) went_back = true;
      last[i] = v;
    }
    if (seen.fault_at && !at_fault) at_fault = last;
    if (now_on && (r[reg::status] & bit(plc_io::StatusBit::safe_state))) safe_state_seen = true;
  }
  void check(const cell::line::Counters& end) const {
    CHECK(safe_state_seen);
    // Recovered from its last episode too (check_row sees the first): off at the end, and good
    // parts accepted since it last went off.
    CHECK_FALSE(on);
    CHECK(end.accepted > accepted_at_last_clear);
    CHECK_FALSE(went_back);
    REQUIRE(at_fault.has_value());
    CHECK(end.parts >= (*at_fault)[0]);
    CHECK(end.accepted >= (*at_fault)[1]);
    CHECK(end.rejected >= (*at_fault)[2]);
    CHECK(end.rejects_fired >= (*at_fault)[3]);
    CHECK(last[0] == end.parts);  // the PLC's last snapshot holds every part the run counted
  }
};

}  // namespace

// Code 7. The frame thread stalls for 2 s in frame 20's grab: 800 mm of belt, 20 frame periods,
// more than twice the 300 mm from the optical axis to the arm, far beyond any scheduling noise (and
// the run is in virtual time: the stall is the clock's, not the host's). The pulses due meanwhile
// go out late, and the parts judged from the frames that waited in the camera's buffers are
// rejected after their strike point has passed the arm. The loop is behind too (code 5).
TEST_CASE("fault matrix: the frame thread stalls past the strike points") {
  SimRunOptions o = row_run(70, 32);
  o.faults.stall_at_frame = 20;
  o.faults.stall_ms = 2000.0;
  Seen s;
  Kept kept;
  bool behind_too = false;
  const auto run = run_row(o, FaultCode::reject_too_late, s, [&](cell::line::CellLoop& loop, Plc&, const Registers& r, Seen& seen) {
    if (!seen.fault_at && seen.period >= 20) seen.fault_at = 20.0;
    kept.cycle(r, seen, FaultCode::reject_too_late, loop.counters().accepted);
    if (test_plc::fault_active(r, FaultCode::frames_dropped)) behind_too = true;
  });
  report("frame thread stalls 2 s", FaultCode::reject_too_late, s);
  check_row(run, s);
  const auto& c = run.tables[0].counters;
  kept.check(c);
  CHECK(behind_too);
  CHECK(c.frames_late > 0);
  CHECK(c.rejects_too_late > 0);  // rejects decided when the part had already passed the arm
  CHECK(s.count == c.rejects_too_late + c.pulses_late);
  // What the stall cost: the parts rejected too late passed the arm unstruck, and code 7 counted
  // every one of them (none passed silently).
  CHECK(run.tables[0].arm->rejected_not_struck > 0);
  CHECK(run.tables[0].arm->rejected_not_struck <= s.count);
  MESSAGE("stall: rejects too late " << c.rejects_too_late << ", pulses late " << c.pulses_late << ", frames late "
                                     << c.frames_late << ", safe-state rejects " << c.safe_state_rejects
                                     << ", last cleared " << kept.last_clear_period - 20.0 << " periods after the stall");
}

// Code 10. Glare hides every part downstream of x = -45 mm for 15 frames (600 mm of belt): the
// gears (20 mm, 40 mm of belt per frame) are seen only upstream of the trigger (-48 mm), where
// none is judged yet, and then no more. A gear first seen whole there is seen once, too few times
// to judge (min_views 2): a part lost. (One first seen cut by the view's edge is seen whole in the
// next frame, twice: it leaves unjudged and is rejected as not inspected, no fault.) The band
// starts far enough downstream that every gear is seen at least once: the cell cannot report a
// part it never saw.
TEST_CASE("fault matrix: a blind band hides the parts after their first view") {
  SimRunOptions o = row_run(71, 32);
  o.faults.blind_from_frame = 20;
  o.faults.blind_frames = 15;
  o.faults.blind_from_x_mm = -45.0;
  o.faults.blind_to_x_mm = 1000.0;  // past the view's downstream edge
  Seen s;
  Kept kept;
  const auto run = run_row(o, FaultCode::part_lost, s, [&](cell::line::CellLoop& loop, Plc&, const Registers& r, Seen& seen) {
    // The fault begins when the loop counts its first lost part: the part's track leaving the view.
    if (!seen.fault_at && loop.counters().parts_lost > 0) seen.fault_at = seen.period;
    kept.cycle(r, seen, FaultCode::part_lost, loop.counters().accepted);
  });
  report("blind band (parts seen once)", FaultCode::part_lost, s);
  check_row(run, s);
  const auto& c = run.tables[0].counters;
  kept.check(c);
  CHECK(c.parts_lost > 0);
  CHECK(s.count == c.parts_lost);
  CHECK(run.tables[0].arm->rejected_not_struck == 0);  // every lost part's reject was scheduled and struck
  REQUIRE(s.fault_at.has_value());
  MESSAGE("blind band: parts lost " << c.parts_lost << ", first counted " << *s.fault_at - 20.0
                                    << " periods after the band began, last cleared " << kept.last_clear_period - 20.0
                                    << " periods after it began, safe-state rejects " << c.safe_state_rejects);
}
