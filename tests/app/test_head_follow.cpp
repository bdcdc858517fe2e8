// The pan/tilt head in the running cell (follow_camera: a fixed inspection camera, and a camera on
// the simulated head that follows accepted parts downstream). The head camera's sighting of the
// followed part is the simulator's truth through the head geometry at the head's true pose (no
// second view is rendered). Gears at the seed's 40 mm/s and at 400 mm/s.
#include <doctest/doctest.h>

#include <cstdlib>
#include <iostream>
#include <memory>
#include <string>

#include <spdlog/sinks/ringbuffer_sink.h>

#include "cell/app/sim_run.hpp"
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
