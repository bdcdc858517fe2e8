// Pure field-I/O pieces (quadrature decoding, confirmation window, configured-speed belt) and
// the GPIO backends' configuration errors (no GPIO chip is needed for those).
#include <doctest/doctest.h>

#include <chrono>
#include <filesystem>
#include <thread>

#include "plc_io/actuator.hpp"
#include "plc_io/belt_sources.hpp"
#include "plc_io/gpio.hpp"
#include "plc_io/quadrature.hpp"
#include "plc_io/reject_confirm.hpp"

using namespace plc_io;

TEST_CASE("quadrature: a forward Gray sequence counts up by one per edge, backward counts down") {
  QuadratureDecoder q;
  q.reset(false, false);
  const bool fwd[][2] = {{false, true}, {true, true}, {true, false}, {false, false}};
  for (int cycle = 0; cycle < 25; ++cycle)
    for (const auto& s : fwd) q.on_levels(s[0], s[1]);
  CHECK(q.count() == 100);
  for (int cycle = 0; cycle < 10; ++cycle)
    for (int i = 3; i >= 0; --i) q.on_levels(fwd[(i + 3) % 4][0], fwd[(i + 3) % 4][1]);
  CHECK(q.count() == 60);
  CHECK(q.errors() == 0);
}

TEST_CASE("quadrature: per-line edge events decode like sampled levels") {
  QuadratureDecoder q;
  q.reset(false, false);
  for (int i = 0; i < 10; ++i) {  // B rises, A rises, B falls, A falls: forward
    q.on_line(false, true);
    q.on_line(true, true);
    q.on_line(false, false);
    q.on_line(true, false);
  }
  CHECK(q.count() == 40);
}

TEST_CASE("quadrature: both lines changing at once is an error, not a count") {
  QuadratureDecoder q;
  q.reset(false, false);
  q.on_levels(true, true);
  CHECK(q.count() == 0);
  CHECK(q.errors() == 1);
  q.on_levels(true, true);  // no change: nothing
  CHECK(q.errors() == 1);
}

TEST_CASE("confirmation inside the window confirms; a missing one latches the fault and counts") {
  RejectConfirmWatcher w(ConfirmConfig{ns_from_ms(100)});
  w.expect(1, ns_from_ms(0));
  w.expect(2, ns_from_ms(50));
  w.expect(3, ns_from_ms(400));
  w.on_confirm(ns_from_ms(30));     // confirms 1
  auto d = w.poll(ns_from_ms(200)); // 2's window (until 150) passed
  REQUIRE(d.size() == 2);
  CHECK(d[0].part_id == 1);
  CHECK(d[0].confirmed);
  CHECK(d[1].part_id == 2);
  CHECK_FALSE(d[1].confirmed);
  CHECK(w.fault());
  CHECK(w.missing() == 1);
  w.clear_fault();
  w.on_confirm(ns_from_ms(450));
  d = w.poll(ns_from_ms(600));
  REQUIRE(d.size() == 1);
  CHECK(d[0].confirmed);
  CHECK_FALSE(w.fault());
  CHECK(w.confirmed() == 2);
}

TEST_CASE("a confirmation edge with no pulse open is counted as unexpected") {
  RejectConfirmWatcher w(ConfirmConfig{ns_from_ms(100)});
  w.on_confirm(ns_from_ms(10));
  CHECK(w.unexpected() == 1);
  w.expect(1, ns_from_ms(100));
  w.on_confirm(ns_from_ms(50));  // before the pulse: not its confirmation
  CHECK(w.unexpected() == 2);
  CHECK(w.poll(ns_from_ms(300)).size() == 1);
  CHECK(w.missing() == 1);
}

TEST_CASE("a late confirmation does not rescue a pulse whose window closed") {
  RejectConfirmWatcher w(ConfirmConfig{ns_from_ms(100)});
  w.expect(1, 0);
  w.on_confirm(ns_from_ms(150));
  CHECK(w.missing() == 1);
  CHECK(w.unexpected() == 1);
  CHECK(w.fault());
}

TEST_CASE("configured-speed belt integrates through speed changes and stops") {
  ConfiguredSpeedBelt b(100.0);
  BeltSample s;
  b.set_speed(ns_from_s(2), 0.0);
  b.read(ns_from_s(3), s);
  CHECK(s.travel_mm == doctest::Approx(200.0));
  CHECK(s.speed_mm_s == 0.0);
  b.set_speed(ns_from_s(4), 50.0);
  b.read(ns_from_s(6), s);
  CHECK(s.travel_mm == doctest::Approx(300.0));
}

TEST_CASE("speed estimator: finite difference over its window") {
  SpeedEstimator e(ns_from_ms(100));
  CHECK(e.update(0, 0.0) == 0.0);
  CHECK(e.update(ns_from_ms(50), 10.0) == 0.0);  // window not reached: previous estimate
  CHECK(e.update(ns_from_ms(100), 25.0) == doctest::Approx(250.0));
}

TEST_CASE("GPIO configuration errors name the key") {
  GpioQuadratureConfig q;
  q.line_b = q.line_a;
  CHECK(validate(q).rfind("line_b:", 0) == 0);
  q.line_b = 1;
  q.mm_per_count = -1;
  CHECK(validate(q).rfind("mm_per_count:", 0) == 0);
  GpioLineConfig l;
  l.chip = "";
  CHECK(validate(l).rfind("chip:", 0) == 0);
  VirtualClock clock;
  GpioRejectOutput out(l, clock);
  CHECK(out.open().code == IoCode::config);
}

TEST_CASE("a GPIO chip that does not exist fails open() with a status naming it, and pulses refuse") {
  VirtualClock clock;
  GpioLineConfig l;
  l.chip = "gpiochip-that-does-not-exist";
  GpioRejectOutput out(l, clock);
  const auto st = out.open();
  CHECK(st.code == IoCode::unavailable);
  CHECK(st.message.find("gpiochip-that-does-not-exist") != std::string::npos);
  CHECK(out.pulse(0, ns_from_ms(10)).code == IoCode::not_open);
  GpioQuadratureConfig q;
  q.chip = "/dev/no-such-gpiochip";
  GpioQuadratureEncoder enc(q, clock);
  CHECK(enc.open().code == IoCode::unavailable);
  BeltSample s;
  CHECK(enc.read(0, s).code == IoCode::not_open);
  CHECK(enc.read_at(0, s).code == IoCode::not_open);
  GpioEdgeInput in(l, clock);
  CHECK_FALSE(in.open().ok());
}

namespace {
// Records the clock at each pulse (no wire: the actuator's timing alone).
struct RecordingOutput final : RejectOutput {
  std::vector<TimeNs> pulses;
  std::string name() const override { return "recording"; }
  IoStatus open() override { return {}; }
  void close() override {}
  IoStatus pulse(TimeNs now, TimeNs) override {
    pulses.push_back(now);
    return {};
  }
};
}  // namespace

TEST_CASE("a travel entry fires early by the arm's latency times the belt's speed at that moment, through a stop") {
  VirtualClock clock;
  RecordingOutput out;
  ConfiguredSpeedBelt belt(250.0);
  Actuator act(out, clock, ActuatorConfig{}, &belt);
  // 250 mm/s until 1 s (250 mm), stopped until 2 s, then 500 mm/s. With 100 ms of latency the
  // pulse goes when travel + 500 x 0.1 = 500, i.e. at travel 450: 2 s + 200 mm / 500 mm/s.
  act.schedule_at_travel(500.0, 1, ns_from_ms(100));
  // Before the stop, at 250 mm/s: travel + 25 = 200 at travel 175, 0.7 s.
  act.schedule_at_travel(200.0, 2, ns_from_ms(100));
  for (TimeNs t = 0; t <= ns_from_s(3); t += ns_from_ms(100)) {  // steps coarser than the belt polls
    act.fire_due(t);  // the belt is read up to t at the speed it had, then changes
    if (t == ns_from_s(1)) belt.set_speed(t, 0.0);
    if (t == ns_from_s(2)) belt.set_speed(t, 500.0);
    clock.sleep_until(t);
  }
  const auto fired = act.take_fired();
  REQUIRE(fired.size() == 2);
  CHECK(fired[0].part_id == 2);
  CHECK(std::llabs(fired[0].scheduled - ns_from_ms(700)) <= ns_from_ms(1));
  CHECK(fired[1].part_id == 1);
  CHECK(std::llabs(fired[1].scheduled - ns_from_ms(2400)) <= ns_from_ms(1));
  REQUIRE(out.pulses.size() == 2);
  CHECK(out.pulses[1] >= fired[1].scheduled);  // never early
}

TEST_CASE("a travel entry handed to the running thread after the belt passed its point fires at once, as late as it is") {
  SteadyClock clock;
  RecordingOutput out;
  ConfiguredSpeedBelt belt(0.0);
  belt.set_speed(clock.now(), 1000.0);  // 1 mm per ms
  BeltSample s;
  REQUIRE(belt.read(clock.now(), s).ok());
  ActuatorConfig ac;
  ac.try_realtime_priority = false;
  Actuator act(out, clock, ac, &belt);
  act.start();
  act.schedule_at_travel(s.travel_mm - 20.0, 9);  // the belt was there 20 ms before s
  for (int i = 0; i < 1000 && act.pending() > 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  act.stop();
  const auto f = act.take_fired();
  REQUIRE(f.size() == 1);
  // Its instant is when the belt was at the point, from the belt's own motion, not the moment the
  // thread found it passed: the lateness says how far off the strike was.
  CHECK(std::llabs(f[0].scheduled - (s.time - ns_from_ms(20))) <= ns_from_ms(0.1));
  CHECK(f[0].lateness() >= ns_from_ms(20));
  REQUIRE(out.pulses.size() == 1);
}
