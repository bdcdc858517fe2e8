#include <doctest/doctest.h>

#include "cell/tracking/reject_scheduler.hpp"
#include "cell/tracking/tracker.hpp"
#include "plc_io/belt_position.hpp"

using namespace cell::tracking;

TEST_CASE("tracker keeps one identity per part as the belt moves") {
  Tracker t;
  // Two parts, seen over 10 frames while the belt moves 5 mm per frame.
  std::uint64_t id_a = 0, id_b = 0;
  for (int f = 0; f < 10; ++f) {
    const double travel = 5.0 * f;
    std::vector<Observation> obs{{-80.0 + travel, -20.0, 20.0, 20.0, true},
                                 {-50.0 + travel + 0.3, 25.0, 20.0, 20.0, true}};
    const auto ids = t.update(obs, travel);
    REQUIRE(ids.size() == 2);
    if (f == 0) {
      id_a = ids[0];
      id_b = ids[1];
      CHECK(id_a != id_b);
    }
    CHECK(ids[0] == id_a);
    CHECK(ids[1] == id_b);
  }
  CHECK(t.live().size() == 2);
  CHECK(t.find(id_a)->u_mm == doctest::Approx(-80.0));
  CHECK(t.find(id_a)->views == 10);
}

TEST_CASE("a view away confirms a track without moving it or missing the others; a part first seen away is placed by it until seen at home") {
  Tracker t(TrackerParams{8.0, 110.0, 2});
  const auto home = t.update({{-50.0, 0.0, 20, 20, true}, {-90.0, 10.0, 20, 20, true}}, 0.0);
  // Away, three frames: the first part seen 0.4 mm off, the second out of that view, and a new
  // part upstream.
  for (int f = 1; f <= 3; ++f) {
    const double travel = 5.0 * f;
    const auto ids = t.update({{-50.4 + travel, 0.2, 21, 20, true}, {-140.0 + travel, -5.0, 20, 20, true}}, travel,
                              View::away);
    REQUIRE(ids.size() == 2);
    CHECK(ids[0] == home[0]);
    CHECK(ids[1] != home[1]);
  }
  REQUIRE(t.live().size() == 3);
  const Track& a = *t.find(home[0]);
  CHECK(a.u_mm == doctest::Approx(-50.0));  // placed by its view at home only
  CHECK(a.views == 1);
  CHECK(a.away_views == 3);
  CHECK(a.away_u_mm == doctest::Approx(-50.4));
  CHECK(a.away_y_mm == doctest::Approx(0.2));
  CHECK(t.find(home[1])->missed == 0);  // not in the view away: not missed there
  const Track& fresh = t.live().back();
  CHECK(fresh.views == 0);
  CHECK(fresh.u_mm == doctest::Approx(-140.0));
  CHECK(fresh.y_mm == doctest::Approx(-5.0));
  CHECK(fresh.length_mm == doctest::Approx(20.0));
  const std::uint64_t fresh_id = fresh.id;
  // At home again: its first view there places it.
  const auto back = t.update({{-139.0 + 20.0, -4.0, 20, 20, true}}, 20.0);
  CHECK(back[0] == fresh_id);
  CHECK(t.find(fresh_id)->u_mm == doctest::Approx(-139.0));
  CHECK(t.find(fresh_id)->y_mm == doctest::Approx(-4.0));
  CHECK(t.find(fresh_id)->views == 1);
  CHECK(t.find(home[0])->missed == 1);  // a frame at home misses what it does not see
}

TEST_CASE("tracker holds identity through a belt stop and a speed change") {
  Tracker t;
  const auto first = t.update({{0.0, 0.0, 20, 20, true}}, 100.0);
  const auto still = t.update({{0.0, 0.0, 20, 20, true}}, 100.0);  // belt stopped
  const auto fast = t.update({{40.0, 0.0, 20, 20, true}}, 140.0);  // 40 mm in one frame
  CHECK(first[0] == still[0]);
  CHECK(first[0] == fast[0]);
}

TEST_CASE("tracker starts a new track for a part outside the gate") {
  Tracker t;
  const auto a = t.update({{0.0, 0.0, 20, 20, true}}, 0.0);
  const auto b = t.update({{30.0, 0.0, 20, 20, true}}, 0.0);
  CHECK(a[0] != b[0]);
}

TEST_CASE("a part departs when its trailing edge passes the view exit") {
  TrackerParams p;
  p.view_exit_x_mm = 100.0;
  Tracker t(p);
  t.update({{50.0, 0.0, 20, 20, true}}, 0.0);  // u = 50, trailing edge at x = 40 + travel
  CHECK(t.take_departed(59.0).empty());
  const auto gone = t.take_departed(61.0);
  REQUIRE(gone.size() == 1);
  CHECK(t.live().empty());
}

TEST_CASE("reject fires early by latency times speed") {
  RejectSchedulerParams p;
  p.arm_x_mm = 300.0;
  p.latency_ms = 20.0;
  const RejectScheduler s(p);
  // Leading edge at u = 10 mm: strikes when travel = 290 mm.
  const auto strike = s.strike_travel_mm(10.0, 0.0);
  REQUIRE(strike);
  CHECK(*strike == doctest::Approx(290.0));
  // At 2000 mm/s, 20 ms of latency is 40 mm: a command sent at travel 250 acts at the strike point,
  // one sent at 249.9 short of it.
  const auto lead = plc_io::ns_from_ms(p.latency_ms);
  CHECK(plc_io::reach_mm({250.0, 2000.0, 0}, lead) == doctest::Approx(*strike));
  CHECK(plc_io::reach_mm({249.9, 2000.0, 0}, lead) < *strike);
  // A stopped belt reaches no further than it is: the strike point is held.
  CHECK(plc_io::reach_mm({200.0, 0.0, 0}, lead) == doctest::Approx(200.0));
}

TEST_CASE("a strike point short of the earliest reach is refused") {
  const RejectScheduler s;
  CHECK(s.strike_travel_mm(290.0, 10.0).has_value());            // strike at 10: just in time
  CHECK_FALSE(s.strike_travel_mm(290.0, 10.001).has_value());    // a hair late: already gone
  CHECK(*s.strike_travel_mm(0.0, 0.0) == doctest::Approx(s.params().arm_x_mm));
}
