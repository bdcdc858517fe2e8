// Field I/O over Modbus against a libmodbus peer: reject coil pulses fired by the Actuator under
// virtual time, reconnect, inhibit, travel-based firing through belt stops (the counter encoder:
// test_belt_encoder.cpp).
#include <doctest/doctest.h>

#include <cmath>
#include <set>
#include <thread>

#include "modbus_peer.hpp"
#include "plc_io/actuator.hpp"
#include "plc_io/belt_sources.hpp"
#include "plc_io/modbus_coil_reject_output.hpp"
#include "plc_io/modbus_edge_input.hpp"
#include "plc_io/reject_confirm.hpp"

using namespace plc_io;
using test_modbus::ModbusPeer;

namespace {

ModbusCoilConfig coil_config(std::uint16_t port, std::uint16_t coil = 3) {
  ModbusCoilConfig c;
  c.link.port = port;
  c.link.response_timeout_ns = ns_from_ms(200);
  c.link.reconnect_interval_ns = ns_from_ms(100);
  c.coil = coil;
  return c;
}

std::vector<test_modbus::CoilWrite> ons(const std::vector<test_modbus::CoilWrite>& w) {
  std::vector<test_modbus::CoilWrite> out;
  for (const auto& x : w)
    if (x.on) out.push_back(x);
  return out;
}

}  // namespace

TEST_CASE("the remote-I/O peer gets one coil pulse per rejected part, none for good ones, each on time") {
  VirtualClock clock;
  ModbusPeer peer(clock);
  ModbusCoilRejectOutput out(coil_config(peer.port()), clock);
  REQUIRE(out.open().ok());
  ActuatorConfig ac;
  ac.pulse_ns = ns_from_ms(15);
  Actuator act(out, clock, ac);
  // 60 parts, one every 40 ms; every third is rejected; the arm is 350 ms downstream.
  std::set<std::uint32_t> rejected;
  std::vector<TimeNs> due;
  for (std::uint32_t id = 0; id < 60; ++id) {
    const TimeNs seen = ns_from_ms(40.0 * id + 3.7);
    if (id % 3 == 1) {
      rejected.insert(id);
      due.push_back(seen + ns_from_ms(350));
      act.schedule_at_time(due.back(), id);
    }
  }
  for (TimeNs t = 0; t <= ns_from_ms(3000); t += ns_from_ms(1)) {
    act.fire_due(t);
    clock.sleep_until(t);
  }
  const auto fired = act.take_fired();
  REQUIRE(fired.size() == rejected.size());
  const auto writes = peer.writes();
  const auto on = ons(writes);
  REQUIRE(on.size() == rejected.size());
  CHECK(writes.size() == 2 * rejected.size() + 1);  // + the inactive level written at open()
  for (std::size_t i = 0; i < on.size(); ++i) {
    CAPTURE(i);
    CHECK(rejected.count(fired[i].part_id) == 1);
    CHECK(fired[i].status.ok());
    CHECK(on[i].coil == 3);
    CHECK(std::llabs(on[i].at - due[i]) <= ns_from_ms(2));
  }
  for (std::size_t i = 1; i < writes.size(); i += 2) {  // each pulse: on, then off 15 ms later
    CHECK(writes[i].on);
    CHECK_FALSE(writes[i + 1].on);
    CHECK(writes[i + 1].at - writes[i].at == ns_from_ms(15));
  }
}

TEST_CASE("inhibited pulses are dropped and counted, not fired") {
  VirtualClock clock;
  ModbusPeer peer(clock);
  ModbusCoilRejectOutput out(coil_config(peer.port()), clock);
  REQUIRE(out.open().ok());
  Actuator act(out, clock, ActuatorConfig{});
  act.set_inhibit(true);
  act.schedule_at_time(ns_from_ms(10), 1);
  act.fire_due(ns_from_ms(20));
  act.set_inhibit(false);
  act.schedule_at_time(ns_from_ms(30), 2);
  act.fire_due(ns_from_ms(40));
  CHECK(act.inhibited() == 1);
  const auto f = act.take_fired();
  REQUIRE(f.size() == 1);
  CHECK(f[0].part_id == 2);
  CHECK(ons(peer.writes()).size() == 1);
}

TEST_CASE("a lost remote-I/O link fails the pulse with a status, then reconnects") {
  VirtualClock clock;
  std::uint16_t port = 0;
  auto cfg = coil_config(0);
  {
    ModbusPeer peer(clock);
    port = peer.port();
    cfg = coil_config(port);
  }
  ModbusCoilRejectOutput out(cfg, clock);
  const auto st = out.pulse(clock.now(), ns_from_ms(10));
  CHECK_FALSE(st.ok());
  CHECK(st.code == IoCode::unavailable);
  CHECK(st.message.find(std::to_string(port)) != std::string::npos);
  ModbusPeer again(clock, port);
  clock.sleep_until(clock.now() + ns_from_ms(150));  // past the reconnect interval
  CHECK(out.pulse(clock.now(), ns_from_ms(10)).ok());
  CHECK(ons(again.writes()).size() == 1);
}

TEST_CASE("travel entries fire where the belt reaches them, through a stop and a speed change") {
  VirtualClock clock;
  ModbusPeer peer(clock);
  ModbusCoilRejectOutput out(coil_config(peer.port()), clock);
  REQUIRE(out.open().ok());
  ConfiguredSpeedBelt belt(250.0);
  ActuatorConfig ac;
  ac.pulse_ns = ns_from_ms(5);
  Actuator act(out, clock, ac, &belt);
  act.schedule_at_travel(500.0, 7);   // 250 mm by 1 s, stop 1 s, then 500 mm/s: reached at 2.5 s
  act.schedule_at_travel(100.0, 8);   // at 0.4 s
  for (TimeNs t = 0; t <= ns_from_ms(3000); t += ns_from_ms(1)) {
    if (t == ns_from_s(1)) belt.set_speed(t, 0.0);
    if (t == ns_from_s(2)) belt.set_speed(t, 500.0);
    act.fire_due(t);
    clock.sleep_until(t);
  }
  const auto f = act.take_fired();
  REQUIRE(f.size() == 2);
  CHECK(f[0].part_id == 8);
  CHECK(std::llabs(f[0].scheduled - ns_from_ms(400)) <= ns_from_ms(1));
  CHECK(f[1].part_id == 7);
  CHECK(std::llabs(f[1].scheduled - ns_from_ms(2500)) <= ns_from_ms(1));
  CHECK(std::llabs(ons(peer.writes())[1].at - ns_from_ms(2500)) <= ns_from_ms(2));
}

TEST_CASE("the real-time actuation thread fires every pulse in order, never early") {
  SteadyClock clock;
  ModbusPeer peer(clock);
  ModbusCoilRejectOutput out(coil_config(peer.port()), clock);
  REQUIRE(out.open().ok());
  ActuatorConfig ac;
  ac.pulse_ns = ns_from_ms(2);
  ac.try_realtime_priority = false;
  Actuator act(out, clock, ac);
  act.start();
  const TimeNs t0 = clock.now() + ns_from_ms(20);
  for (std::uint32_t i = 0; i < 8; ++i) act.schedule_at_time(t0 + ns_from_ms(10.0 * (7 - i)), 7 - i);
  for (int i = 0; i < 500 && act.pending() > 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  act.stop();
  CHECK(act.pending() == 0);
  const auto f = act.take_fired();
  REQUIRE(f.size() == 8);
  for (std::uint32_t i = 0; i < 8; ++i) {
    CHECK(f[i].part_id == i);
    CHECK(f[i].lateness() >= 0);
    CHECK(f[i].status.ok());
  }
  CHECK(ons(peer.writes()).size() == 8);
}

TEST_CASE("configuration errors name the key") {
  ModbusCounterConfig c;
  c.bits = 24;
  CHECK(validate(c).rfind("bits:", 0) == 0);
  c.bits = 16;
  c.mm_per_count = 0;
  CHECK(validate(c).rfind("mm_per_count:", 0) == 0);
  ModbusCoilConfig k;
  k.link.port = 0;
  CHECK(validate(k).rfind("port:", 0) == 0);
}

TEST_CASE("counter unwrapping: 16-bit wraps both ways") {
  CounterUnwrapper u(16);
  CHECK(u.update(65530) == 65530);
  CHECK(u.update(4) == 65540);
  CHECK(u.update(65534) == 65534);
}

TEST_CASE("the real-time thread fires a travel entry when the moving belt reaches it") {
  SteadyClock clock;
  ModbusPeer peer(clock);
  ModbusCoilRejectOutput out(coil_config(peer.port()), clock);
  REQUIRE(out.open().ok());
  ConfiguredSpeedBelt belt(0.0);
  belt.set_speed(clock.now(), 1000.0);  // 1 mm per ms from now
  BeltSample s;
  belt.read(clock.now(), s);
  ActuatorConfig ac;
  ac.pulse_ns = ns_from_ms(1);
  ac.try_realtime_priority = false;
  Actuator act(out, clock, ac, &belt);
  act.schedule_at_travel(s.travel_mm + 40.0, 5);
  act.start();
  for (int i = 0; i < 1000 && act.pending() > 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  std::this_thread::sleep_for(std::chrono::milliseconds(10));
  act.stop();
  const auto f = act.take_fired();
  REQUIRE(f.size() == 1);
  BeltSample at;
  belt.read(f[0].fired, at);
  CHECK(at.travel_mm >= s.travel_mm + 40.0 - 0.01);  // never before the belt got there
  CHECK(f[0].status.ok());
}

TEST_CASE("reject confirmation over a remote discrete input: confirmed pulses count, a missing one latches the fault") {
  VirtualClock clock;
  ModbusPeer peer(clock);
  ModbusEdgeInputConfig ic;
  ic.link.port = peer.port();
  ic.link.response_timeout_ns = ns_from_ms(200);
  ic.address = 2;
  ModbusEdgeInput sensor(ic, clock);
  RejectConfirmWatcher watch(ConfirmConfig{ns_from_ms(80)});
  std::vector<TimeNs> edges;
  auto step_until = [&](TimeNs end) {
    for (TimeNs t = clock.now(); t <= end; t += ns_from_ms(2)) {
      clock.sleep_until(t);
      edges.clear();
      REQUIRE(sensor.poll(t, edges).ok());
      for (TimeNs e : edges) watch.on_confirm(e);
      (void)watch.poll(t);
    }
  };
  watch.expect(1, ns_from_ms(10));
  step_until(ns_from_ms(40));
  peer.set_input_bit(2, true);  // the arm's sensor sees the part at ~40 ms
  step_until(ns_from_ms(60));
  peer.set_input_bit(2, false);
  step_until(ns_from_ms(200));
  CHECK(watch.confirmed() == 1);
  CHECK_FALSE(watch.fault());
  watch.expect(2, ns_from_ms(210));  // this one never shows up at the sensor
  step_until(ns_from_ms(400));
  CHECK(watch.missing() == 1);
  CHECK(watch.fault());
}
