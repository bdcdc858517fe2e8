// The server on loopback against raw frames: the conformance table, truncation, slow and silent
// clients, the connection cap, write protection, and snapshot consistency under concurrent publish.
#include <doctest/doctest.h>

#include <algorithm>
#include <atomic>
#include <memory>
#include <thread>

#include "conformance_cases.hpp"
#include "plc_io/modbus_server.hpp"
#include "tcp_client.hpp"

using namespace test_modbus;
using namespace plc_io;

namespace {

constexpr int reply_wait_ms = 1000;  // bound on every wait; replies come in well under 5 ms

struct Fixture {
  SteadyClock clock;
  std::unique_ptr<ModbusServer> server;
  explicit Fixture(ModbusServerConfig c = {}) {
    c.port = 0;
    c.request_timeout_ns = ns_from_ms(150);
    server = std::make_unique<ModbusServer>(c, clock);
    const auto st = server->start();
    REQUIRE_MESSAGE(st.ok(), st.message);
  }
  std::uint16_t port() const { return server->port(); }
};

std::vector<std::uint8_t> read_input_frame(std::uint16_t tid, std::uint16_t addr, std::uint16_t n) {
  return req(tid, 1, {4, hi(addr), lo(addr), hi(n), lo(n)});
}

std::vector<std::uint8_t> concat(std::vector<std::uint8_t> a, const std::vector<std::uint8_t>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

// The test value register answers 0x1234: a good request's reply.
void expect_good_reply(TcpClient& c, std::uint16_t tid) {
  const auto r = c.recv_adu(reply_wait_ms);
  REQUIRE(r.size() == 11);
  CHECK(r == adu(tid, 0, 5, 1, {4, 2, 0x12, 0x34}));
}

}  // namespace

TEST_CASE("every malformed request gets its exact answer at once and the request behind it is answered") {
  Fixture f;
  double worst_ms = 0;
  int checked = 0;
  for (const auto& k : conformance_cases()) {
    CAPTURE(k.name);
    TcpClient c(f.port());
    const auto t0 = std::chrono::steady_clock::now();
    c.send_bytes(concat(k.frame, read_input_frame(0x7777, 1, 1)));
    if (k.answer == Answer::close) {
      CHECK(c.closed_within(reply_wait_ms));
      worst_ms = std::max(worst_ms, ms_since(t0));
    } else {
      if (k.answer == Answer::reply) {
        CHECK(c.recv_adu(reply_wait_ms) == k.reply);
        worst_ms = std::max(worst_ms, ms_since(t0));
      }
      expect_good_reply(c, 0x7777);
    }
    ++checked;
  }
  CHECK(checked >= 40);
  MESSAGE("conformance: " << checked << " cases, slowest answer " << worst_ms << " ms");
  CHECK(worst_ms < 100.0);  // libmodbus 3.1.6 waits 500 ms here
  CHECK(f.server->stats().exceptions >= 40);
}

TEST_CASE("the bad and the good request sent apart (two sends) are both answered") {
  Fixture f;
  TcpClient c(f.port());
  c.send_bytes(req(1, 1, {4, 0, 0, 0, 200}));
  CHECK(c.recv_adu(reply_wait_ms) == exc(1, 1, 4, 3));
  c.send_bytes(read_input_frame(2, 1, 1));
  expect_good_reply(c, 2);
}

TEST_CASE("a frame cut short is closed at the request deadline while others are served") {
  Fixture f;
  TcpClient cut(f.port());
  auto frame = read_input_frame(1, 0, 10);
  frame.resize(9);  // MBAP says 6 bytes follow the length, 3 come
  cut.send_bytes(frame);
  TcpClient header_only(f.port());
  header_only.send_bytes(std::vector<std::uint8_t>{0, 1, 0, 0, 0});
  TcpClient good(f.port());
  for (std::uint16_t i = 0; i < 20; ++i) {
    good.send_bytes(read_input_frame(i, 1, 1));
    expect_good_reply(good, i);
  }
  CHECK(cut.closed_within(reply_wait_ms));
  CHECK(header_only.closed_within(reply_wait_ms));
  CHECK(f.server->stats().closed_timeout >= 2);
}

TEST_CASE("a slow client and silent connections do not hold up a well-behaved client") {
  Fixture f;
  std::vector<std::unique_ptr<TcpClient>> silent;
  for (int i = 0; i < 8; ++i) silent.push_back(std::make_unique<TcpClient>(f.port()));
  std::atomic<bool> slow_closed{false};
  std::thread slow([&] {
    TcpClient s(f.port());
    const auto frame = read_input_frame(9, 0, 1);
    for (std::uint8_t b : frame) {
      s.send_bytes(std::span(&b, 1));
      if (s.closed_within(400)) break;  // a byte every 400 ms, until the server gives up on it
    }
    slow_closed = s.closed_within(reply_wait_ms);
  });
  TcpClient good(f.port());
  double worst_ms = 0;
  for (std::uint16_t i = 0; i < 100; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    good.send_bytes(read_input_frame(i, 1, 1));
    expect_good_reply(good, i);
    worst_ms = std::max(worst_ms, ms_since(t0));
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  slow.join();
  CHECK(slow_closed);
  MESSAGE("well-behaved client's slowest reply next to a slow client: " << worst_ms << " ms");
  CHECK(worst_ms < 100.0);
  for (auto& s : silent) CHECK_FALSE(s->closed_within(1));  // idle, not mid-request: kept
}

TEST_CASE("when the connection cap is reached the connection idle longest is closed") {
  ModbusServerConfig c;
  c.max_connections = 4;
  Fixture f(c);
  std::vector<std::unique_ptr<TcpClient>> cs;
  for (std::uint16_t i = 0; i < 4; ++i) {
    cs.push_back(std::make_unique<TcpClient>(f.port()));
    cs.back()->send_bytes(read_input_frame(i, 1, 1));
    expect_good_reply(*cs.back(), i);
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  cs[0]->send_bytes(read_input_frame(50, 1, 1));  // the first is now the most recently active
  expect_good_reply(*cs[0], 50);
  TcpClient newcomer(f.port());
  newcomer.send_bytes(read_input_frame(60, 1, 1));
  expect_good_reply(newcomer, 60);
  CHECK(cs[1]->closed_within(reply_wait_ms));  // idle longest
  cs[0]->send_bytes(read_input_frame(51, 1, 1));
  expect_good_reply(*cs[0], 51);
  CHECK(f.server->stats().closed_full == 1);
}

TEST_CASE("read-only mode refuses writes with exception 01 and still serves reads") {
  ModbusServerConfig c;
  c.read_only = true;
  Fixture f(c);
  TcpClient cl(f.port());
  cl.send_bytes(req(1, 1, {6, 0, 0, 0, 1}));
  CHECK(cl.recv_adu(reply_wait_ms) == exc(1, 1, 6, 1));
  cl.send_bytes(read_input_frame(2, 1, 1));
  expect_good_reply(cl, 2);
  CHECK_FALSE(f.server->take_commands().online_request);
}

TEST_CASE("the write allow-list lets listed addresses write and refuses the others") {
  for (const char* allowed : {"127.0.0.1", "127.0.0.2"}) {
    ModbusServerConfig c;
    c.write_allow_list = {allowed};
    Fixture f(c);
    TcpClient cl(f.port());
    cl.send_bytes(req(1, 1, {6, 0, 0, 0, 1}));
    const bool may_write = std::string(allowed) == "127.0.0.1";
    CHECK(cl.recv_adu(reply_wait_ms) == (may_write ? req(1, 1, {6, 0, 0, 0, 1}) : exc(1, 1, 6, 1)));
    CHECK(f.server->take_commands().online_request == may_write);
  }
}

TEST_CASE("a bad allow-list entry is a configuration error naming the key") {
  SteadyClock clock;
  ModbusServerConfig c;
  c.port = 0;
  c.write_allow_list = {"plc.local"};
  ModbusServer s(c, clock);
  const auto st = s.start();
  CHECK(st.code == IoCode::config);
  CHECK(st.message.find("write_allow_list") != std::string::npos);
}

TEST_CASE("pipelined requests are answered in order") {
  Fixture f;
  TcpClient cl(f.port());
  std::vector<std::uint8_t> all;
  for (std::uint16_t i = 0; i < 20; ++i) all = concat(all, read_input_frame(i, 1, 1));
  cl.send_bytes(all);
  for (std::uint16_t i = 0; i < 20; ++i) expect_good_reply(cl, i);
}

TEST_CASE("a full-map read is always one consistent snapshot while the cell publishes") {
  Fixture f;
  std::atomic<bool> stop{false};
  std::thread cell([&] {
    CellSnapshot s;
    for (std::uint32_t k = 1; !stop; ++k) {
      s.counters.total = k * 3;
      s.counters.accepts = k * 2;
      s.counters.rejects = k;
      s.sequence = k;
      s.counters.rejects_fired = k;
      f.server->publish(s);
    }
  });
  TcpClient cl(f.port());
  int reads = 0;
  for (std::uint16_t i = 0; i < 300; ++i) {
    cl.send_bytes(read_input_frame(i, 0, reg::input_count));
    const auto r = cl.recv_adu(reply_wait_ms);
    REQUIRE(r.size() == 9u + 2u * reg::input_count);
    auto u32 = [&](std::uint16_t a) {
      const std::size_t o = 9 + 2 * a;
      return std::uint32_t{r[o]} << 24 | std::uint32_t{r[o + 1]} << 16 | std::uint32_t{r[o + 2]} << 8 | r[o + 3];
    };
    const auto k = u32(reg::inspection_sequence);
    CHECK(u32(reg::count_total) == 3 * k);
    CHECK(u32(reg::count_accepts) == 2 * k);
    CHECK(u32(reg::count_rejects) == k);
    CHECK(u32(reg::count_rejects_fired) == k);
    ++reads;
  }
  stop = true;
  cell.join();
  CHECK(reads == 300);
}

TEST_CASE("sixteen clients polling at once are all answered") {
  Fixture f;
  std::vector<std::thread> ts;
  std::atomic<int> answered{0};
  for (int t = 0; t < 16; ++t) {
    ts.emplace_back([&] {
      TcpClient c(f.port());
      for (std::uint16_t i = 0; i < 50; ++i) {
        c.send_bytes(read_input_frame(i, 1, 1));
        if (c.recv_adu(reply_wait_ms) == adu(i, 0, 5, 1, {4, 2, 0x12, 0x34})) ++answered;
      }
    });
  }
  for (auto& t : ts) t.join();
  CHECK(answered == 16 * 50);
  CHECK(f.server->stats().closed_full == 0);
}
