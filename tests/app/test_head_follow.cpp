// The pan/tilt head in the running cell (follow_camera: a fixed inspection camera, and a camera on
// the simulated head that follows accepted parts downstream). The head camera's sighting of the
// followed part is the simulator's truth through the head geometry at the head's true pose (no
// second view is rendered). Gears at the seed's 40 mm/s and at 400 mm/s. And the seed's
// arrangement (inspection_on_head): the simulated camera renders the view from the head's pose, the
// loop inspects only frames taken at home.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdlib>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <spdlog/sinks/ringbuffer_sink.h>

#include "cell/app/sim_run.hpp"
#include "cell/sim/line.hpp"
#include "plc_client.hpp"
#include "plc_io/log.hpp"
#include "short_run.hpp"

using cell::app::HeadKind;
using cell::app::LineConfig;
using cell::tracking::AimLaw;

namespace {

LineConfig gear_line(double speed_mm_s, int parts = 10) {
  cell::app::SimRunOptions o = short_run("gear", parts, 31, 0.3);
  o.speed_mm_s = speed_mm_s;
  return cell::app::to_line_config(o);
}

LineConfig with_head(LineConfig c, AimLaw law) {
  c.head.kind = HeadKind::sim;
  c.head.aim.law = law;
  return c;
}

// Every verdict as the PLC and the records see it: its number, what was decided, where the part is.
void check_same_verdicts(const cell::app::RunResult& a, const cell::app::RunResult& b) {
  REQUIRE(a.verdicts.size() == b.verdicts.size());
  for (std::size_t i = 0; i < a.verdicts.size(); ++i) {
    const auto& x = a.verdicts[i].event;
    const auto& y = b.verdicts[i].event;
    INFO("verdict " << i);
    CHECK(x.sequence == y.sequence);
    CHECK(x.verdict.accept == y.verdict.accept);
    CHECK(x.verdict.reason == y.verdict.reason);
    CHECK(x.belt_u_mm == y.belt_u_mm);
    CHECK(x.reject_scheduled == y.reject_scheduled);
  }
}

bool print() { return std::getenv("CELL_PRINT_TRACKING") != nullptr; }

}  // namespace

TEST_CASE("followed parts stay inside the tolerance area with the predictive law, verdicts as without the head") {
  for (const double v : {40.0, 400.0}) {
    const LineConfig plain = gear_line(v);
    const auto fixed = cell::app::run_line(plain);
    for (const AimLaw law : {AimLaw::predictive, AimLaw::region_division}) {
      const auto followed = cell::app::run_line(with_head(plain, law));
      INFO(cell::tracking::to_string(law) << " at " << v << " mm/s");
      if (print()) std::cout << "gear, " << v << " mm/s, " << cell::tracking::to_string(law) << ":\n"
                             << cell::line::format_tables(followed.tables);
      REQUIRE(followed.tables.size() == 1);
      REQUIRE(followed.tables[0].head.has_value());
      CHECK_FALSE(fixed.tables[0].head.has_value());
      const cell::line::HeadReport& h = *followed.tables[0].head;
      check_same_verdicts(fixed, followed);
      CHECK(followed.tables[0].all_right() == fixed.tables[0].all_right());
      CHECK(h.faults == 0);
      CHECK(h.commands_refused == 0);
      CHECK(h.aim.follows >= 2);
      CHECK(h.aim.lost == 0);
      CHECK(h.aim.followed_to_end_of_reach + h.following_at_end == h.aim.follows);  // the run's end may cut the last
      CHECK(h.sightings > 0);
      CHECK(h.aim.follow_s > 0.0);
      if (law == AimLaw::predictive) {
        CHECK(h.aim.inside_share() >= 0.95);
      } else {
        CHECK(h.aim.error_max_px < 320.0);  // discrete moves: off centre between them, never out of view
      }
      // The table and --json carry the head's figures.
      const auto j = cell::line::to_json(followed.tables[0]);
      CHECK(j.at("head").at("follows") == h.aim.follows);
      CHECK(j.at("head").at("inside_tolerance_share") == h.aim.inside_share());
      CHECK(cell::line::format_tables(followed.tables).find("inside tolerance area (%)") != std::string::npos);
    }
  }
}

TEST_CASE("a head that stops answering is the head fault: logged, counted, shown to the PLC with the head's state, pose and followed part; the cell keeps inspecting") {
  auto sink = std::make_shared<spdlog::sinks::ringbuffer_sink_mt>(256);
  plc_io::log_sinks()->add_sink(sink);
  LineConfig c = with_head(gear_line(400.0, 14), AimLaw::predictive);
  const auto fixed = cell::app::run_line(gear_line(400.0, 14));
  cell::app::RunHooks hooks;
  hooks.faults.head_silent_from_s = 1.5;
  hooks.faults.head_silent_for_s = 1.0;
  c.plc = true;
  c.plc_server.port = static_cast<std::uint16_t>(free_port());
  test_plc::Plc plc(c.plc_server.port);
  bool connected = false, seen_active = false, seen_cleared = false, seen_following = false;
  using plc_io::HeadStateCode;
  namespace reg = plc_io::reg;
  auto state_is = [](const test_plc::Registers& r, HeadStateCode code) { return r[reg::head_state] == static_cast<std::uint16_t>(code); };
  hooks.each_cycle = [&](cell::line::CellLoop&) {
    if (!connected) connected = plc.connect();
    if (!connected) return;
    const auto r = plc.read();
    CHECK(r[reg::map_version] == 3);
    CHECK(r[reg::head_state] >= 1);  // a head is present: never 0
    CHECK(r[reg::head_state] <= 4);
    const float pan = plc.f32_at(r, reg::head_pan_deg);
    CHECK(pan >= c.head.aim.limits.pan_min_deg);
    CHECK(pan <= c.head.aim.limits.pan_max_deg);
    const std::uint32_t followed = test_plc::u32_at(r, reg::head_followed_sequence);
    if (state_is(r, HeadStateCode::following)) {
      seen_following = true;
      CHECK(followed >= 1);  // an accepted part's result sequence, already published
      CHECK(followed <= test_plc::u32_at(r, reg::inspection_sequence));
    } else {
      CHECK(followed == 0);
    }
    const bool active = test_plc::fault_active(r, plc_io::FaultCode::head);
    if (active) {
      seen_active = true;
      CHECK(state_is(r, HeadStateCode::fault));
      CHECK(r[reg::fault_code] == static_cast<std::uint16_t>(plc_io::FaultCode::head));
      CHECK(test_plc::fault_count(r, plc_io::FaultCode::head) == 1);
    } else if (seen_active) {
      seen_cleared = true;  // by itself, once the head answers again
      CHECK(test_plc::fault_count(r, plc_io::FaultCode::head) == 1);
    }
  };
  const auto run = cell::app::run_line(c, hooks);
  plc_io::log_sinks()->remove_sink(sink);
  REQUIRE(connected);
  CHECK(seen_active);
  CHECK(seen_cleared);
  CHECK(seen_following);
  REQUIRE(run.tables[0].head.has_value());
  const cell::line::HeadReport& h = *run.tables[0].head;
  CHECK(h.faults == 1);
  check_same_verdicts(fixed, run);
  bool logged = false;
  for (const std::string& line : sink->last_formatted())
    logged = logged || (line.find("[head]") != std::string::npos && line.find("does not answer") != std::string::npos);
  CHECK(logged);
  CHECK(h.aim.follows >= 1);  // it follows again once it answers
}

// The seed's arrangement: its one camera, the inspection camera, on the simulated head. A sparse
// belt (gaps of 60-300 mm) leaves the head time to follow between parts.
namespace {

// Cans on the seed's dense belt (sim-head-line.yaml's): enough for a few follows.
constexpr int kDenseCans = 30;
constexpr std::uint64_t kDenseSeed = 7;

LineConfig inspection_head_line(double speed_mm_s, AimLaw law, int parts) {
  LineConfig c = with_head(gear_line(speed_mm_s, parts), law);
  c.head.aim.arrangement = cell::tracking::Arrangement::inspection_on_head;
  c.sim.gap_min_mm = 60.0;
  c.sim.gap_max_mm = 300.0;
  return c;
}

// What the test sees of the run: the simulator's parts, and per frame its belt travel and whether
// the loop inspected it (the head at home at its exposure).
struct HeadRun {
  cell::app::RunResult result;
  std::vector<cell::sim::TruthPart> truth;
  std::vector<std::pair<double, bool>> frames;  // travel, inspected
  struct Away {
    double travel_mm;
    cell::line::CellLoop::PlacedFrame::AwaySighting seen;
  };
  std::vector<Away> away;  // every tracked part seen in a frame taken away, where the pose put it
};

HeadRun run_inspection_head(const LineConfig& c, const cell::sim::SimFaults& faults = {}) {
  HeadRun r;
  cell::app::RunHooks hooks;
  hooks.faults = faults;
  hooks.wrap_camera = [&r](std::unique_ptr<cell::camera::Camera> cam, cell::sim::Line* line) {
    if (line != nullptr) r.truth = line->truth();
    return cam;
  };
  std::optional<std::uint64_t> last;
  hooks.each_cycle = [&](cell::line::CellLoop& loop) {
    const auto f = loop.last_placed_frame();
    if (!f || (last && f->sequence == *last)) return;
    last = f->sequence;
    r.frames.emplace_back(f->travel_mm, f->inspected);
    for (const auto& a : f->away_parts) r.away.push_back({f->travel_mm, a});
  };
  r.result = cell::app::run_line(c, hooks);
  return r;
}

// A part the loop can judge only in a frame taken at home with the part wholly in view past the
// trigger line, its template's ring of belt inside the frame. The parts with no such frame were
// missed because the head was away: computed here from the frames and the simulator's parts.
int parts_missed(const HeadRun& r, const LineConfig& c) {
  const double left_mm = -c.width_px / 2.0 / c.px_per_mm, right_mm = -left_mm;
  int missed = 0;
  for (const auto& p : r.truth) {
    const double trigger_mm = (left_mm + p.length_mm / 2.0) / 2.0;
    const double last_mm = right_mm - p.length_mm / 2.0 - 8.0 / c.px_per_mm;  // the template's ring
    bool judged_at_home = false;
    for (const auto& [travel, inspected] : r.frames) {
      const double x = p.u_mm + travel;
      judged_at_home = judged_at_home || (inspected && x >= trigger_mm && x <= last_mm);
    }
    if (!judged_at_home) ++missed;
  }
  return missed;
}

// Inspection first: frames taken away while a part was entering the view (its leading edge in the
// view at home, its centre not yet at the trigger line, where the next entry stops counting it).
int away_while_entering(const HeadRun& r, const LineConfig& c) {
  const double left_mm = -c.width_px / 2.0 / c.px_per_mm;
  int away = 0;
  for (const auto& [travel, inspected] : r.frames) {
    if (inspected) continue;
    for (const auto& p : r.truth) {
      const double trigger_mm = (left_mm + p.length_mm / 2.0) / 2.0;
      if (p.leading_edge_u_mm() + travel >= left_mm && p.u_mm + travel < trigger_mm) ++away;
    }
  }
  return away;
}

// Every part judged right, or rejected as not inspected because the head was away (counted), or,
// never seen at all, announced by the frames-lost fault; no defective part accepted.
void check_inspection_on_head(const HeadRun& r, int missed) {
  REQUIRE(r.result.tables.size() == 1);
  const cell::line::RunTable& t = r.result.tables[0];
  REQUIRE(t.head.has_value());
  REQUIRE(t.truth.has_value());
  const cell::line::Counters& n = t.counters;
  CHECK(t.head->arrangement == "inspection_on_head");
  CHECK(t.truth->escapes == 0);
  CHECK(t.truth->duplicate_verdicts == 0);
  CHECK(t.truth->parts_on_belt == r.truth.size());
  CHECK(n.parts + t.truth->never_judged == r.truth.size());  // no phantom verdicts from frames taken away
  for (const auto& v : r.result.verdicts) {
    REQUIRE(v.part.has_value());
    INFO("verdict " << v.event.sequence << " " << cell::line::to_string(v.event.verdict.reason));
    if (v.event.verdict.reason != cell::line::Reason::not_inspected) CHECK(v.event.verdict.accept == v.part->good);
  }
  const auto not_inspected = n.rejected_by_reason[static_cast<std::size_t>(cell::line::Reason::not_inspected)];
  CHECK(not_inspected == n.unjudged_while_away + n.safe_state_rejects);
  CHECK(n.unjudged_while_away + t.truth->never_judged == static_cast<std::uint64_t>(missed));
  if (t.truth->never_judged > 0) CHECK(n.timing_faults > 0);  // a part crossed unseen: the cell said so
  const auto j = cell::line::to_json(t);
  CHECK(j.at("unjudged_while_away") == n.unjudged_while_away);
  CHECK(j.at("frames_away") == n.frames_away);
  CHECK(j.at("parts_seen_away") == n.parts_seen_away);
  CHECK(cell::line::format_tables(r.result.tables).find("unjudged while away") != std::string::npos);
  CHECK(cell::line::format_tables(r.result.tables).find("parts seen while away") != std::string::npos);
}

// The parts seen while the head was away are where the simulator put them, each tracked under one
// id, a real part's: none counted twice, no phantom. Returns how many parts were seen away.
std::size_t check_away_sightings(const HeadRun& r) {
  std::map<std::uint64_t, std::size_t> part_of;  // track id -> truth part
  std::map<std::size_t, std::uint64_t> id_of;
  double worst_mm = 0.0;
  for (const auto& [travel, seen] : r.away) {
    std::size_t best = 0;
    double best_d = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < r.truth.size(); ++i) {
      const double d = std::hypot(r.truth[i].u_mm + travel - seen.x_mm, r.truth[i].y_mm - seen.y_mm);
      if (d < best_d) best_d = d, best = i;
    }
    INFO("track " << seen.part_id << " at travel " << travel << " mm, seen at " << seen.x_mm << ", " << seen.y_mm);
    CHECK(best_d < 1.0);
    worst_mm = std::max(worst_mm, best_d);
    const auto [p, new_id] = part_of.emplace(seen.part_id, best);
    CHECK(p->second == best);  // one track follows one part
    const auto [q, new_part] = id_of.emplace(best, seen.part_id);
    CHECK(q->second == seen.part_id);  // one part has one track
  }
  if (print()) std::cout << r.away.size() << " sightings away of " << id_of.size() << " parts, worst " << worst_mm << " mm\n";
  return id_of.size();
}

}  // namespace

TEST_CASE("with the inspection camera on the head, at 40 and 400 mm/s with both laws, every part is judged right and none is judged away from home") {
  for (const double v : {40.0, 400.0}) {
    for (const AimLaw law : {AimLaw::predictive, AimLaw::region_division}) {
      const LineConfig c = inspection_head_line(v, law, v < 100 ? 16 : 40);  // 16 parts: about 90 s of belt at 40 mm/s
      const HeadRun r = run_inspection_head(c);
      INFO(cell::tracking::to_string(law) << " at " << v << " mm/s");
      if (print()) std::cout << "inspection on head, gear, " << v << " mm/s, " << cell::tracking::to_string(law) << " ("
                             << r.result.elapsed_s << " s):\n" << cell::line::format_tables(r.result.tables);
      const int missed = parts_missed(r, c);
      check_inspection_on_head(r, missed);
      CHECK(missed == 0);  // the head is home again before each part enters
      CHECK(away_while_entering(r, c) == 0);
      CHECK((r.result.tables[0].counters.frames_away > 0) == (r.result.tables[0].head->aim.follows > 0));
      CHECK(r.result.tables[0].counters.timing_faults == 0);
      CHECK(r.result.tables[0].counters.safe_state_rejects == 0);
      const cell::line::HeadReport& h = *r.result.tables[0].head;
      // At 400 mm/s a part's stretch of whole views (193 mm) is 0.48 s of belt: too short to follow
      // and come home, so the head stays home; at 40 mm/s it follows in the gaps.
      if (v < 100) CHECK(h.aim.follows >= 1);
      if (law == AimLaw::predictive && h.aim.follows > 0) CHECK(h.aim.inside_share() >= 0.95);
      // While it follows, the parts in its view are tracked through its pose.
      const std::size_t seen_away = check_away_sightings(r);
      if (h.aim.follows > 0) CHECK(seen_away >= 1);
      CHECK(r.result.tables[0].counters.parts_seen_away == seen_away);  // the table counts each part once
      if (v < 100 && law == AimLaw::predictive) {
        // As when frames taken away were only counted.
        LineConfig counted_only = c;
        counted_only.head.track_away = false;
        const HeadRun before = run_inspection_head(counted_only);
        check_same_verdicts(before.result, r.result);
        CHECK(before.away.empty());
        CHECK(before.result.tables[0].counters.frames_away > 0);
        // (Frames away may be fewer now: a part seen entering upstream while the head is away
        // waits for its verdict, and the head comes home for it.)
      }
      CHECK(h.aim.lost == 0);
      CHECK(h.faults == 0);
      CHECK(h.commands_refused == 0);
    }
  }
}

TEST_CASE("with the inspection camera on the head, cans on the seed's dense belt are followed in the short gaps, inside the tolerance area at least 95 % of their follow time") {
  // Gaps of 15-60 mm: the head follows only when no part waits in view and the next is far enough
  // upstream: here 3 follows in 4.2 s (14 frames each), every one ended for the next part's entry.
  // The frame that ends a follow still shows where the part was over the last interval followed
  // (left out, the share was 92.9 %).
  cell::app::SimRunOptions o = short_run("can", kDenseCans, kDenseSeed, 0.25);
  o.speed_mm_s = 40.0;
  LineConfig c = with_head(cell::app::to_line_config(o), AimLaw::predictive);
  c.head.aim.arrangement = cell::tracking::Arrangement::inspection_on_head;
  const HeadRun r = run_inspection_head(c);
  if (print()) std::cout << "inspection on head, dense cans, 40 mm/s:\n" << cell::line::format_tables(r.result.tables);
  const int missed = parts_missed(r, c);
  check_inspection_on_head(r, missed);
  CHECK(missed == 0);
  CHECK(r.result.tables[0].counters.unjudged_while_away == 0);
  const cell::line::HeadReport& h = *r.result.tables[0].head;
  CHECK(h.aim.follows >= 2);
  CHECK(h.aim.ended_for_inspection + h.following_at_end == h.aim.follows);
  CHECK(h.aim.inside_share() >= 0.95);
}

TEST_CASE("with the inspection camera on the head, a part sensor upstream of the view brings the head home for each part, without the simulator's knowledge") {
  // The simulated light barrier (part_sensor kind sim) goes through the same path as a GPIO line or
  // a discrete input would: its edges, placed by the belt, are the next entries. Far enough
  // upstream, the head is home exactly where the simulator's truth brings it home.
  const LineConfig told_c = inspection_head_line(40.0, AimLaw::predictive, 16);
  const HeadRun told = run_inspection_head(told_c);
  for (const double upstream_mm : {60.0, 400.0}) {
    LineConfig c = told_c;
    c.field_io.part_sensor = cell::app::PartSensorKind::sim;
    c.field_io.part_sensor_upstream_mm = upstream_mm;
    const HeadRun r = run_inspection_head(c);
    INFO("sensor " << upstream_mm << " mm upstream");
    if (print()) std::cout << "inspection on head, part sensor " << upstream_mm << " mm upstream, gear, 40 mm/s:\n"
                           << cell::line::format_tables(r.result.tables);
    const int missed = parts_missed(r, c);
    check_inspection_on_head(r, missed);
    CHECK(missed == 0);
    CHECK(away_while_entering(r, c) == 0);  // home before each part enters, told only by the sensor
    const cell::line::HeadReport& h = *r.result.tables[0].head;
    CHECK(h.aim.follows >= 1);
    CHECK(h.aim.ended_for_inspection >= 1);  // a sensed part ends a follow
    CHECK(h.aim.inside_share() >= 0.95);
    CHECK(r.result.tables[0].counters.timing_faults == 0);
    CHECK(r.result.tables[0].counters.unjudged_while_away == 0);
    CHECK(r.frames == told.frames);  // every frame at home or away as with the truth
  }
  // A sensor too close to the view tells the head too late: parts enter while it is still away.
  LineConfig late = told_c;
  late.field_io.part_sensor = cell::app::PartSensorKind::sim;
  late.field_io.part_sensor_upstream_mm = 1.0;
  const HeadRun r = run_inspection_head(late);
  check_inspection_on_head(r, parts_missed(r, late));
  CHECK(away_while_entering(r, late) > 0);
}

TEST_CASE("with the inspection camera on a head that stops answering, no part passes unjudged without the cell saying so") {
  // 400 mm/s, the head silent for 2 s: its pose unreadable, no frame is inspected, and 800 mm of belt
  // pass, several parts' worth. Parts the loop was tracking leave unjudged and are rejected as not
  // inspected; parts that crossed the whole view meanwhile were never seen, and the frames-lost
  // fault (the safe state) says so when frames at home resume.
  const LineConfig c = inspection_head_line(400.0, AimLaw::predictive, 40);
  cell::sim::SimFaults faults;
  faults.head_silent_from_s = 3.0;
  faults.head_silent_for_s = 2.0;
  const HeadRun r = run_inspection_head(c, faults);
  const int missed = parts_missed(r, c);
  INFO("missed " << missed);
  check_inspection_on_head(r, missed);
  CHECK(missed >= 2);  // the silence did make the cell miss parts: the case tests what it says
  const cell::line::Counters& n = r.result.tables[0].counters;
  CHECK(n.frames_away > 0);
  CHECK(r.result.tables[0].head->faults >= 1);
  CHECK(n.timing_faults > 0);  // 800 mm between two frames at home: more than a part's stretch of views
  // The safe state came while the head was still silent, so parts judged after it were rejected.
  CHECK(n.safe_state_rejects > 0);
  if (print()) std::cout << "inspection on head, head silent 2 s, 400 mm/s:\n" << cell::line::format_tables(r.result.tables);
}
