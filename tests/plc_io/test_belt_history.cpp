// Belt history with literal samples: interpolation for a past instant, a short bridge past the
// newest sample, and a plain refusal outside; the configured-speed source's history of changes
// and the speeds it refuses.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>

#include "plc_io/belt_history.hpp"
#include "plc_io/belt_sources.hpp"

using namespace plc_io;

namespace {
BeltSample at(double ms, double travel, double speed) { return {travel, speed, ns_from_ms(ms)}; }
constexpr double not_a_number = std::numeric_limits<double>::quiet_NaN();
constexpr double infinite = std::numeric_limits<double>::infinity();
}  // namespace

TEST_CASE("a past instant between two samples is interpolated in travel and speed") {
  BeltHistory h;
  REQUIRE(h.add(at(0, 0.0, 100.0)).ok());
  REQUIRE(h.add(at(10, 1.0, 100.0)).ok());
  REQUIRE(h.add(at(20, 3.0, 300.0)).ok());
  BeltSample s;
  REQUIRE(h.at(ns_from_ms(15), s).ok());
  CHECK(s.travel_mm == doctest::Approx(2.0));
  CHECK(s.speed_mm_s == doctest::Approx(200.0));
  CHECK(s.time == ns_from_ms(15));
  REQUIRE(h.at(ns_from_ms(10), s).ok());  // exactly on a sample
  CHECK(s.travel_mm == doctest::Approx(1.0));
  REQUIRE(h.at(0, s).ok());
  CHECK(s.travel_mm == 0.0);
  REQUIRE(h.at(ns_from_ms(2.5), s).ok());
  CHECK(s.travel_mm == doctest::Approx(0.25));
}

TEST_CASE("past the newest sample the travel is bridged at its speed, for a short while only") {
  BeltHistory h(BeltHistoryConfig{16, ns_from_ms(5)});
  REQUIRE(h.add(at(0, 10.0, 200.0)).ok());
  BeltSample s;
  REQUIRE(h.at(ns_from_ms(4), s).ok());
  CHECK(s.travel_mm == doctest::Approx(10.8));
  const auto st = h.at(ns_from_ms(6), s);
  CHECK(st.code == IoCode::unavailable);
  CHECK(st.message.find("no belt sample for 6") != std::string::npos);
}

TEST_CASE("an instant older than the history, or any instant before the first sample, is refused") {
  BeltHistory empty;
  BeltSample s;
  CHECK(empty.at(0, s).code == IoCode::unavailable);
  BeltHistory h(BeltHistoryConfig{4, ns_from_ms(5)});
  for (int i = 0; i < 10; ++i) REQUIRE(h.add(at(i, i * 0.1, 100.0)).ok());  // keeps 6..9 ms
  CHECK(h.at(ns_from_ms(6), s).ok());
  CHECK(s.travel_mm == doctest::Approx(0.6));
  const auto st = h.at(ns_from_ms(5.5), s);
  CHECK(st.code == IoCode::unavailable);
  CHECK(st.message.find("does not reach back") != std::string::npos);
  CHECK(h.newest()->time == ns_from_ms(9));
}

TEST_CASE("samples that go back in time or are not finite are refused and change nothing") {
  BeltHistory h;
  REQUIRE(h.add(at(10, 5.0, 1.0)).ok());
  CHECK(h.add(at(9, 6.0, 1.0)).code == IoCode::bad_value);
  CHECK(h.add(at(11, not_a_number, 1.0)).code == IoCode::bad_value);
  CHECK(h.add(at(11, infinite, 1.0)).code == IoCode::bad_value);
  CHECK(h.add(at(11, 1.0, not_a_number)).code == IoCode::bad_value);
  CHECK(h.newest()->travel_mm == 5.0);
  REQUIRE(h.add(at(10, 5.5, 1.0)).ok());  // the same instant again is allowed: the later one wins
  BeltSample s;
  REQUIRE(h.at(ns_from_ms(10), s).ok());
  CHECK(s.travel_mm == doctest::Approx(5.5));
}

TEST_CASE("interpolation agrees with a plain scan over many samples of a changing belt") {
  BeltHistory h(BeltHistoryConfig{300, ns_from_ms(1)});
  std::vector<BeltSample> all;
  double travel = 0.0;
  for (int i = 0; i < 1000; ++i) {  // irregular spacing, speed varying
    const double speed = 100.0 + 50.0 * std::sin(i * 0.1);
    const TimeNs t = ns_from_ms(i * 1.7) + (i % 3) * 100'000;
    if (!all.empty()) travel += speed * s_from_ns(t - all.back().time);
    all.push_back({travel, speed, t});
    REQUIRE(h.add(all.back()).ok());
  }
  for (std::size_t k = 700; k + 1 < all.size(); k += 7) {
    const BeltSample& a = all[k];
    const BeltSample& b = all[k + 1];
    const TimeNs t = a.time + (b.time - a.time) / 3;
    BeltSample s;
    REQUIRE(h.at(t, s).ok());
    const double f = static_cast<double>(t - a.time) / static_cast<double>(b.time - a.time);
    CAPTURE(k);
    CHECK(s.travel_mm == doctest::Approx(a.travel_mm + f * (b.travel_mm - a.travel_mm)));
  }
}

TEST_CASE("the configured speed answers for past instants through its speed changes") {
  ConfiguredSpeedBelt belt(100.0);
  REQUIRE(belt.open().ok());
  REQUIRE(belt.set_speed(ns_from_s(1), 0.0).ok());
  REQUIRE(belt.set_speed(ns_from_s(2), 300.0).ok());
  BeltSample s;
  REQUIRE(belt.read_at(ns_from_ms(500), s).ok());
  CHECK(s.travel_mm == doctest::Approx(50.0));
  REQUIRE(belt.read_at(ns_from_ms(1500), s).ok());
  CHECK(s.travel_mm == doctest::Approx(100.0));
  CHECK(s.speed_mm_s == 0.0);
  REQUIRE(belt.read(ns_from_ms(2500), s).ok());
  CHECK(s.travel_mm == doctest::Approx(250.0));
  REQUIRE(belt.read_at(ns_from_ms(700), s).ok());  // an instant before the last change, after it
  CHECK(s.travel_mm == doctest::Approx(70.0));
}

TEST_CASE("the configured speed refuses non-finite, negative and above-maximum speeds and keeps its own") {
  ConfiguredSpeedBelt belt(100.0, 2000.0);
  for (double bad : {not_a_number, infinite, -infinite, -1.0, 2000.5}) {
    CAPTURE(bad);
    const auto st = belt.set_speed(ns_from_ms(10), bad);
    CHECK(st.code == IoCode::bad_value);
    CHECK(st.message.rfind("belt speed: expected a finite speed in [0, 2000", 0) == 0);
  }
  BeltSample s;
  REQUIRE(belt.read(ns_from_s(1), s).ok());
  CHECK(s.travel_mm == doctest::Approx(100.0));
  CHECK(belt.set_speed(ns_from_s(1), 2000.0).ok());
  CHECK(belt.set_speed(ns_from_s(1), 0.0).ok());  // a stopped belt is a speed
  ConfiguredSpeedBelt configured_bad(-5.0);
  CHECK(configured_bad.open().code == IoCode::config);
}

TEST_CASE("the configured speed keeps its last changes only, and says when an instant is older") {
  ConfiguredSpeedBelt belt(10.0);
  for (std::size_t i = 1; i <= ConfiguredSpeedBelt::kept_changes + 5; ++i)
    REQUIRE(belt.set_speed(ns_from_s(static_cast<double>(i)), 10.0 + static_cast<double>(i)).ok());
  BeltSample s;
  CHECK(belt.read_at(ns_from_s(1.5), s).code == IoCode::unavailable);
  CHECK(belt.read_at(ns_from_s(60.5), s).ok());
}
