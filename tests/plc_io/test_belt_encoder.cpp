// The Modbus counter encoder against a real libmodbus server on loopback: one poller thread owns
// the link and publishes timestamped samples; readers (several threads) only read the history,
// get the travel at a past instant, and a plain status when the device is gone.
#include <doctest/doctest.h>

#include <atomic>
#include <cmath>
#include <chrono>
#include <thread>

#include "modbus_peer.hpp"
#include "plc_io/belt_sources.hpp"

using namespace plc_io;
using test_modbus::ModbusPeer;

namespace {

ModbusCounterConfig counter_config(std::uint16_t port) {
  ModbusCounterConfig c;
  c.link.port = port;
  c.link.response_timeout_ns = ns_from_ms(200);
  c.link.reconnect_interval_ns = ns_from_ms(20);
  c.address = 4;
  c.mm_per_count = 0.05;
  c.speed_window_ns = ns_from_ms(10);
  c.poll_period_ns = ns_from_ms(1);
  c.history.capacity = 2000;
  return c;
}

void set_counter(ModbusPeer& peer, std::uint32_t v) {
  peer.set_holding(4, static_cast<std::uint16_t>(v >> 16));
  peer.set_holding(5, static_cast<std::uint16_t>(v & 0xFFFF));
}

// Waits (at most 3 s) until the encoder has published `counts`.
bool wait_counts(const ModbusCounterEncoder& enc, std::int64_t counts) {
  for (int i = 0; i < 3000; ++i) {
    if (enc.counts() == counts) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return false;
}

// Waits (at most 3 s) for a fresh answer from a belt at rest (its speed estimate back to 0).
bool read_at_rest(ModbusCounterEncoder& enc, const Clock& clock, BeltSample& s) {
  for (int i = 0; i < 3000; ++i) {
    if (enc.read(clock.now(), s).ok() && s.speed_mm_s == 0.0) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return false;
}

}  // namespace

TEST_CASE("a wrapping 32-bit counter becomes belt travel since start, published by the poller") {
  SteadyClock clock;
  ModbusPeer peer(clock);
  ModbusCounterEncoder enc(counter_config(peer.port()), clock);
  set_counter(peer, 0xFFFFF000u);  // just below the wrap
  REQUIRE(enc.open().ok());
  BeltSample s;
  REQUIRE(read_at_rest(enc, clock, s));
  CHECK(s.travel_mm == 0.0);
  set_counter(peer, 0x00001000u);  // 0x2000 counts later, across the wrap
  REQUIRE(wait_counts(enc, 0xFFFFF000ll + 0x2000));
  REQUIRE(read_at_rest(enc, clock, s));
  CHECK(s.travel_mm == doctest::Approx(0x2000 * 0.05));
}

TEST_CASE("the travel at a past instant comes from the history, not from the counter now") {
  SteadyClock clock;
  ModbusPeer peer(clock);
  ModbusCounterEncoder enc(counter_config(peer.port()), clock);
  set_counter(peer, 1000);
  REQUIRE(enc.open().ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // samples at 1000 around `exposure`
  const TimeNs exposure = clock.now();
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  set_counter(peer, 3000);  // the belt moved 100 mm since the exposure
  REQUIRE(wait_counts(enc, 3000));
  BeltSample then, now;
  REQUIRE(enc.read_at(exposure, then).ok());
  CHECK(then.travel_mm == doctest::Approx(0.0));
  CHECK(then.time == exposure);
  REQUIRE(read_at_rest(enc, clock, now));
  CHECK(now.travel_mm == doctest::Approx(100.0));
  const auto st = enc.read_at(exposure - ns_from_s(60), then);  // before the encoder was open
  CHECK(st.code == IoCode::unavailable);
}

TEST_CASE("a device that goes away gives a status naming it, and the travel comes back with it") {
  SteadyClock clock;
  auto peer = std::make_unique<ModbusPeer>(clock);
  const std::uint16_t port = peer->port();
  auto cfg = counter_config(port);
  cfg.history.max_extrapolation_ns = ns_from_ms(30);
  ModbusCounterEncoder enc(cfg, clock);
  set_counter(*peer, 500);
  REQUIRE(enc.open().ok());
  peer.reset();  // the remote I/O is gone
  BeltSample s;
  IoStatus st;
  for (int i = 0; i < 2000; ++i) {
    st = enc.read(clock.now(), s);
    if (!st.ok()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  CHECK(st.code == IoCode::unavailable);
  CHECK(st.message.find("modbus counter 4 at 127.0.0.1:" + std::to_string(port)) != std::string::npos);
  CHECK(st.message.find("last poll:") != std::string::npos);
  CHECK(enc.failed_polls() > 0);
  ModbusPeer again(clock, port);
  set_counter(again, 700);  // 200 counts further: the unwrapped travel goes on from before
  REQUIRE(wait_counts(enc, 700));
  REQUIRE(read_at_rest(enc, clock, s));
  CHECK(s.travel_mm == doctest::Approx(10.0));
}

TEST_CASE("readers on several threads never touch the link, while the device dies and comes back") {
  SteadyClock clock;
  auto peer = std::make_unique<ModbusPeer>(clock);
  const std::uint16_t port = peer->port();
  ModbusCounterEncoder enc(counter_config(port), clock);
  set_counter(*peer, 0);
  REQUIRE(enc.open().ok());
  std::atomic<bool> stop{false};
  std::atomic<long> ok{0}, refused{0}, wrong{0};
  std::vector<std::thread> readers;
  for (int r = 0; r < 3; ++r) {
    readers.emplace_back([&, r] {
      while (!stop) {
        BeltSample s;
        const TimeNs now = clock.now();
        const IoStatus st = r == 0 ? enc.read(now, s) : enc.read_at(now - ns_from_ms(2 * r), s);
        if (st.ok()) ++ok;
        else if (st.code == IoCode::unavailable) ++refused;
        else ++wrong;
        // (A restarted peer serves 0 until the test sets its counter: the travel may dip, even
        // below 0 when extrapolated at the speed of that dip, but it is always a number.)
        if (st.ok() && !std::isfinite(s.travel_mm)) ++wrong;
        std::this_thread::yield();
      }
    });
  }
  for (std::uint32_t k = 1; k <= 4; ++k) {
    set_counter(*peer, k * 1000);
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
    peer.reset();
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
    peer = std::make_unique<ModbusPeer>(clock, port);
    set_counter(*peer, k * 1000);
  }
  REQUIRE(wait_counts(enc, 4000));
  stop = true;
  for (auto& t : readers) t.join();
  MESSAGE("reads answered " << ok.load() << ", refused while the device was away " << refused.load());
  CHECK(wrong == 0);
  CHECK(ok > 0);
  CHECK(refused > 0);
  BeltSample s;
  REQUIRE(read_at_rest(enc, clock, s));
  CHECK(s.travel_mm == doctest::Approx(200.0));
}

TEST_CASE("before open and after close the encoder says so") {
  SteadyClock clock;
  ModbusPeer peer(clock);
  ModbusCounterEncoder enc(counter_config(peer.port()), clock);
  BeltSample s;
  CHECK(enc.read(clock.now(), s).code == IoCode::not_open);
  REQUIRE(enc.open().ok());
  enc.close();
  CHECK(enc.read(clock.now() + ns_from_s(1), s).code == IoCode::not_open);
}

TEST_CASE("a dead device is refused at open") {
  SteadyClock clock;
  std::uint16_t port = 0;
  {
    ModbusPeer gone(clock);
    port = gone.port();
  }
  ModbusCounterEncoder enc(counter_config(port), clock);
  const auto st = enc.open();
  CHECK_FALSE(st.ok());
  CHECK(st.message.find("127.0.0.1:" + std::to_string(port)) != std::string::npos);
}
