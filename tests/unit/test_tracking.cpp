#include <doctest/doctest.h>

#include "cell/tracking/reject_scheduler.hpp"
#include "cell/tracking/tracker.hpp"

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
  RejectScheduler s(p);
  // Leading edge at u = 10 mm: strikes when travel = 290 mm.
  REQUIRE(s.schedule(7, 10.0, 0.0));
  const auto next = s.next();
  REQUIRE(next);
  CHECK(next->strike_travel_mm == doctest::Approx(290.0));
  // At 2000 mm/s, 20 ms of latency is 40 mm: the command goes at travel 250.
  CHECK(s.command_travel_mm(*next, 2000.0) == doctest::Approx(250.0));
  CHECK(s.take_due(249.9, 2000.0).empty());
  const auto due = s.take_due(250.0, 2000.0);
  REQUIRE(due.size() == 1);
  CHECK(due[0].part_id == 7);
  CHECK(s.pending() == 0);
}

TEST_CASE("reject scheduler keeps pulses in belt order and refuses a passed strike point") {
  RejectScheduler s;
  REQUIRE(s.schedule(1, 50.0, 0.0));
  REQUIRE(s.schedule(2, 80.0, 0.0));  // further downstream: strikes first
  CHECK(s.next()->part_id == 2);
  CHECK_FALSE(s.schedule(3, 290.0, 20.0));  // strike at 10 < travel 20: already gone
  const auto due = s.take_due(1000.0, 40.0);
  REQUIRE(due.size() == 2);
  CHECK(due[0].part_id == 2);
  CHECK(due[1].part_id == 1);
}

TEST_CASE("a stopped belt holds the reject point") {
  RejectScheduler s;
  REQUIRE(s.schedule(1, 0.0, 0.0));  // strike at travel 300
  CHECK(s.take_due(200.0, 0.0).empty());  // belt stopped at 200: nothing fires, however long
  CHECK(s.take_due(200.0, 0.0).empty());
  CHECK(s.take_due(300.0, 0.0).size() == 1);
}
