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
