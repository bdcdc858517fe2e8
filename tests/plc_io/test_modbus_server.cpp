// The server on loopback against raw frames: the conformance table, truncation, slow and silent
// clients, the connection cap, write protection, and snapshot consistency under concurrent publish.
#include <doctest/doctest.h>

#include <algorithm>
#include <atomic>
#include <limits>
#include <memory>
#include <thread>

#include <fcntl.h>
#include <sys/resource.h>

#include "conformance_cases.hpp"
#include <spdlog/sinks/ringbuffer_sink.h>

#include "plc_io/log.hpp"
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
  std::string worst_case;
  std::vector<double> times;
  int checked = 0;
  for (const auto& k : conformance_cases()) {
    CAPTURE(k.name);
    TcpClient c(f.port());
    const auto t0 = std::chrono::steady_clock::now();
    c.send_bytes(concat(k.frame, read_input_frame(0x7777, 1, 1)));
    if (k.answer == Answer::close) {
      CHECK(c.closed_within(reply_wait_ms));
    } else {
      if (k.answer == Answer::reply) CHECK(c.recv_adu(reply_wait_ms) == k.reply);
      expect_good_reply(c, 0x7777);
    }
    const double ms = ms_since(t0);  // the answer (or close), plus the good reply behind it
    times.push_back(ms);
    if (ms > worst_ms) {
      worst_ms = ms;
      worst_case = k.name;
    }
    ++checked;
  }
  CHECK(checked >= 40);
  std::sort(times.begin(), times.end());
  MESSAGE("conformance: " << checked << " cases, median " << times[times.size() / 2] << " ms, slowest "
                          << worst_ms << " ms (" << worst_case << ")");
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
  c.min_idle_to_replace_ns = 0;  // any connection not waiting on a request counts as idle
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
  c.writes = WritePolicy::none;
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
    ts.emplace_back([&, t] {
      const std::string source = "127.0.0." + std::to_string(t + 1);  // one each: no address at its cap
      TcpClient c(f.port(), source.c_str());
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

TEST_CASE("an idle timeout, when configured, closes connections that stay silent") {
  ModbusServerConfig c;
  c.idle_timeout_ns = ns_from_ms(100);
  Fixture f(c);
  TcpClient idle(f.port());
  TcpClient busy(f.port());
  for (std::uint16_t i = 0; i < 30; ++i) {
    busy.send_bytes(read_input_frame(i, 1, 1));
    expect_good_reply(busy, i);
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  CHECK(idle.closed_within(reply_wait_ms));
  busy.send_bytes(read_input_frame(99, 1, 1));
  expect_good_reply(busy, 99);
}

TEST_CASE("the PLC's writes reach take_commands and the acknowledge comes back over the wire") {
  Fixture f;
  TcpClient plc(f.port());
  plc.send_bytes(req(1, 1, {16, 0, 0, 0, 3, 6, 0, 0x04, 0, 9, 0, 1}));  // reset counters, recipe 9, beat 1
  CHECK(plc.recv_adu(reply_wait_ms) == req(1, 1, {16, 0, 0, 0, 3}));
  const auto cmd = f.server->take_commands();
  CHECK(cmd.reset_counters);
  CHECK(cmd.requested_recipe == 9);
  CHECK(cmd.plc_heartbeat == 1);
  f.server->publish(CellSnapshot{});
  plc.send_bytes(read_input_frame(2, reg::ack, 1));
  CHECK(plc.recv_adu(reply_wait_ms) == adu(2, 0, 5, 1, {4, 2, 0, 0x04}));
}

TEST_CASE("a flood of silent connections does not push out a PLC that polls slowly") {
  ModbusServerConfig c;
  c.max_connections = 16;
  Fixture f(c);
  TcpClient plc(f.port());
  plc.send_bytes(read_input_frame(1, 1, 1));
  expect_good_reply(plc, 1);
  std::this_thread::sleep_for(std::chrono::milliseconds(30));  // the PLC is now the idlest
  std::vector<std::unique_ptr<TcpClient>> flood;
  for (int i = 0; i < 40; ++i) flood.push_back(std::make_unique<TcpClient>(f.port()));
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  const auto t0 = std::chrono::steady_clock::now();
  plc.send_bytes(read_input_frame(2, 1, 1));
  expect_good_reply(plc, 2);
  MESSAGE("PLC reply behind 40 silent connects: " << ms_since(t0) << " ms");
  CHECK(f.server->stats().closed_full >= 24);
  CHECK(f.server->stats().open <= 16);
}

TEST_CASE("answers queued before a framing error are sent before the connection closes") {
  Fixture f;
  TcpClient c(f.port());
  c.send_bytes(concat(read_input_frame(5, 1, 1), adu(6, 0, 0, 1, {})));
  expect_good_reply(c, 5);
  CHECK(c.closed_within(reply_wait_ms));
}

TEST_CASE("connections on descriptors above 1024 are served (epoll, not select)") {
  rlimit saved{};
  REQUIRE(getrlimit(RLIMIT_NOFILE, &saved) == 0);
  if (saved.rlim_cur < 1200) {  // a process may raise its soft limit up to the hard one
    rlimit raised = saved;
    raised.rlim_cur = std::min<rlim_t>(saved.rlim_max, 2048);
    REQUIRE_MESSAGE(setrlimit(RLIMIT_NOFILE, &raised) == 0, "cannot raise RLIMIT_NOFILE to reach descriptor 1024");
    REQUIRE_MESSAGE(raised.rlim_cur >= 1200, "RLIMIT_NOFILE's hard limit " << saved.rlim_max << " is under 1200");
  }
  std::vector<int> filler;
  while (filler.empty() || filler.back() < 1030) filler.push_back(::open("/dev/null", O_RDONLY | O_CLOEXEC));
  {
    Fixture f;
    TcpClient c(f.port());
    CHECK(c.fd() > 1024);
    for (std::uint16_t i = 0; i < 5; ++i) {
      c.send_bytes(read_input_frame(i, 1, 1));
      expect_good_reply(c, i);
    }
  }
  for (int fd : filler) ::close(fd);
  setrlimit(RLIMIT_NOFILE, &saved);
}

TEST_CASE("a client that sends requests but never reads its replies is closed; the others are served") {
  Fixture f;
  TcpClient hog(f.port());
  const int small = 4096;  // small buffers, so the backlog builds up at the server quickly
  setsockopt(hog.fd(), SOL_SOCKET, SO_RCVBUF, &small, sizeof small);
  std::vector<std::uint8_t> burst;
  for (std::uint16_t i = 0; i < 1000; ++i) burst = concat(burst, read_input_frame(i, 0, reg::input_count));
  TcpClient good(f.port());
  bool hog_closed = false;
  for (int round = 0; round < 200 && !hog_closed; ++round) {
    const ssize_t n = ::send(hog.fd(), burst.data(), burst.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK) hog_closed = true;
    good.send_bytes(read_input_frame(static_cast<std::uint16_t>(round), 1, 1));
    expect_good_reply(good, static_cast<std::uint16_t>(round));
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  CHECK(hog_closed);
}


// ---- failsafe: who may write, what may be written, one request = one change ----

namespace {

std::vector<std::uint8_t> write_multiple(std::uint16_t tid, std::uint16_t address, std::vector<std::uint16_t> values) {
  std::vector<std::uint8_t> pdu = {16, hi(address), lo(address), hi(static_cast<unsigned>(values.size())),
                                   lo(static_cast<unsigned>(values.size())), static_cast<std::uint8_t>(2 * values.size())};
  for (auto v : values) {
    pdu.push_back(hi(v));
    pdu.push_back(lo(v));
  }
  std::vector<std::uint8_t> f = adu(tid, 0, static_cast<std::uint16_t>(pdu.size() + 1), 1, {});
  f.insert(f.end(), pdu.begin(), pdu.end());
  return f;
}

std::array<std::uint16_t, 2> speed_words(float v) {
  std::array<std::uint16_t, 2> w{};
  put_f32(w, v, WordOrder::high_first);
  return w;
}

// Captures what the named loggers write (every logger made by plc_io::logger()).
struct LogCapture {
  std::shared_ptr<spdlog::sinks::ringbuffer_sink_mt> sink = std::make_shared<spdlog::sinks::ringbuffer_sink_mt>(256);
  LogCapture() { log_sinks()->add_sink(sink); }
  ~LogCapture() { log_sinks()->remove_sink(sink); }
  std::string text() const {
    std::string all;
    for (const auto& line : sink->last_formatted()) all += line;
    return all;
  }
};

// The PLC at 127.0.0.1 on the allow-list, 2 slots kept for it, at most 6 connections per address.
ModbusServerConfig plc_listed(std::size_t max_connections) {
  ModbusServerConfig c;
  c.write_allow_list = {"127.0.0.1"};
  c.max_connections = max_connections;
  c.max_connections_per_address = 6;
  c.reserved_for_allow_list = 2;
  return c;
}

}  // namespace

TEST_CASE("every complete request in one segment is answered in order, whatever the one before it was") {
  Fixture f;
  std::vector<std::uint8_t> all;
  std::vector<std::uint8_t> expected;
  int cases = 0;
  for (const auto& k : conformance_cases()) {
    if (k.answer == Answer::close) continue;
    all = concat(all, k.frame);
    if (k.answer == Answer::reply) expected = concat(expected, k.reply);
    ++cases;
  }
  all = concat(all, read_input_frame(0x7777, 1, 1));
  expected = concat(expected, adu(0x7777, 0, 5, 1, {4, 2, 0x12, 0x34}));
  TcpClient c(f.port());
  c.send_bytes(all);  // several kB: the server reads it in pieces that cut frames anywhere
  CHECK(c.recv_bytes(expected.size(), reply_wait_ms) == expected);
  MESSAGE(cases << " malformed requests back to back, then a good one: all answered in order");
}

TEST_CASE("a request behind an illegal quantity in the same segment is answered") {
  Fixture f;
  std::vector<std::uint8_t> full124 = adu(1, 0, 255, 1, {16, 0, 0, 0, 124, 248});
  full124.resize(full124.size() + 248, 0);
  const std::vector<std::pair<std::vector<std::uint8_t>, std::vector<std::uint8_t>>> bad = {
      {req(1, 1, {4, 0, 0, 0, 200}), exc(1, 1, 4, 3)},
      {req(1, 1, {3, 0, 0, 0, 0}), exc(1, 1, 3, 3)},
      {req(1, 1, {16, 0, 0, 0, 0, 0}), exc(1, 1, 16, 3)},
      {full124, exc(1, 1, 16, 3)},
  };
  for (const auto& [frame, answer] : bad) {
    TcpClient c(f.port());
    c.send_bytes(concat(frame, read_input_frame(2, 1, 1)));
    CHECK(c.recv_adu(reply_wait_ms) == answer);
    expect_good_reply(c, 2);
  }
}

TEST_CASE("writes: none refuses every write; the reads go on") {
  ModbusServerConfig c;
  c.writes = WritePolicy::none;
  Fixture f(c);
  TcpClient cl(f.port());
  cl.send_bytes(write_multiple(1, 0, {1, 2}));
  CHECK(cl.recv_adu(reply_wait_ms) == exc(1, 1, 16, 1));
  cl.send_bytes(read_input_frame(3, 1, 1));
  expect_good_reply(cl, 3);
}

TEST_CASE("a bind beyond loopback without an allow-list refuses to start unless writes: any is said") {
  for (const char* bind : {"0.0.0.0", "192.0.2.10"}) {
    ModbusServerConfig c;
    c.bind_address = bind;
    const auto why = validate(c);
    CAPTURE(bind);
    CHECK(why.rfind("writes: a server bound to " + std::string(bind) + " (not loopback)", 0) == 0);
    CHECK(why.find("write_allow_list") != std::string::npos);
    SteadyClock clock;
    c.port = 0;
    ModbusServer s(c, clock);
    const auto st = s.start();  // refused before it binds
    CHECK(st.code == IoCode::config);
    CHECK(st.message == why);
    c.writes = WritePolicy::any;
    CHECK(validate(c).empty());
    c.writes = WritePolicy::none;
    CHECK(validate(c).empty());
    c.writes = WritePolicy::allow_list;
    c.write_allow_list = {"192.0.2.1"};
    CHECK(validate(c).empty());
  }
  ModbusServerConfig loop;
  loop.bind_address = "127.0.0.5";
  CHECK(validate(loop).empty());
  loop.write_allow_list = {"127.0.0.1"};
  loop.reserved_for_allow_list = loop.max_connections;
  CHECK(validate(loop).rfind("reserved_for_allow_list:", 0) == 0);
}

TEST_CASE("the belt speed over the wire: torn and non-finite writes refused, one function 16 taken") {
  Fixture f;
  TcpClient plc(f.port());
  const auto w = speed_words(420.0f);
  plc.send_bytes(req(1, 1, {6, 0, 3, hi(w[0]), lo(w[0])}));  // half a float
  CHECK(plc.recv_adu(reply_wait_ms) == exc(1, 1, 6, 2));
  plc.send_bytes(req(2, 1, {6, 0, 4, hi(w[1]), lo(w[1])}));  // the other half: still no speed
  CHECK(plc.recv_adu(reply_wait_ms) == exc(2, 1, 6, 2));
  CHECK_FALSE(f.server->take_commands().belt_speed_mm_s.has_value());
  for (float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(), -40.0f, 0.0f, 2e4f}) {
    const auto b = speed_words(bad);
    plc.send_bytes(write_multiple(3, 3, {b[0], b[1]}));
    CHECK(plc.recv_adu(reply_wait_ms) == exc(3, 1, 16, 3));
  }
  CHECK_FALSE(f.server->take_commands().belt_speed_mm_s.has_value());
  plc.send_bytes(write_multiple(4, 3, {w[0], w[1]}));
  CHECK(plc.recv_adu(reply_wait_ms) == req(4, 1, {16, 0, 3, 0, 2}));
  CHECK(f.server->take_commands().belt_speed_mm_s.value() == 420.0f);
}

TEST_CASE("control and the requested recipe in one function 16 switch the recipe") {
  Fixture f;
  TcpClient plc(f.port());
  plc.send_bytes(write_multiple(1, 0, {bit(ControlBit::execute_recipe_change), 7}));
  CHECK(plc.recv_adu(reply_wait_ms) == req(1, 1, {16, 0, 0, 0, 2}));
  const auto cmd = f.server->take_commands();
  REQUIRE(cmd.recipe_change.has_value());
  CHECK(*cmd.recipe_change == 7);
}

TEST_CASE("every change of reject inhibit is logged with the writer's address, counted, and shown") {
  LogCapture log;
  Fixture f;
  TcpClient writer(f.port(), "127.0.0.9");
  writer.send_bytes(req(1, 1, {6, 0, 0, 0, bit(ControlBit::reject_inhibit)}));
  CHECK(writer.recv_adu(reply_wait_ms).size() == 12);
  CHECK(f.server->take_commands().reject_inhibit);
  f.server->publish(CellSnapshot{});
  writer.send_bytes(req(2, 1, {6, 0, 0, 0, bit(ControlBit::reject_inhibit) | bit(ControlBit::online_request)}));
  CHECK(writer.recv_adu(reply_wait_ms).size() == 12);  // no change of the inhibit: not logged
  writer.send_bytes(read_input_frame(3, reg::status, 1));
  const auto st = writer.recv_adu(reply_wait_ms);
  REQUIRE(st.size() == 11);
  CHECK(((st[9] << 8 | st[10]) & bit(StatusBit::reject_inhibited)) != 0);
  TcpClient other(f.port(), "127.0.0.10");
  other.send_bytes(req(4, 1, {6, 0, 0, 0, 0}));
  CHECK(other.recv_adu(reply_wait_ms).size() == 12);
  other.send_bytes(read_input_frame(5, reg::count_reject_inhibit_changes, 2));
  CHECK(other.recv_adu(reply_wait_ms) == adu(5, 0, 7, 1, {4, 4, 0, 0, 0, 2}));
  const std::string text = log.text();
  CHECK(text.find("reject inhibit set by 127.0.0.9:") != std::string::npos);
  CHECK(text.find("reject inhibit cleared by 127.0.0.10:") != std::string::npos);
  CHECK(text.find("[modbus]") != std::string::npos);
}

TEST_CASE("fast pollers from other addresses never push out the allow-listed PLC") {
  Fixture f(plc_listed(16));
  TcpClient plc(f.port(), "127.0.0.1");
  std::atomic<bool> stop{false};
  std::atomic<int> poller_replies{0};
  std::vector<std::thread> pollers;
  for (int t = 0; t < 20; ++t) {  // 20 pollers over 4 addresses, reconnecting when closed
    pollers.emplace_back([&, t] {
      const std::string source = "127.0.0." + std::to_string(2 + t % 4);
      for (std::uint16_t i = 0; !stop && i < 2000;) {
        TcpClient p(f.port(), source.c_str());
        for (; !stop && i < 2000; ++i) {
          p.send_bytes(read_input_frame(i, 1, 1));
          if (p.recv_adu(200).size() != 11) break;  // closed to make room: connect again
          ++poller_replies;
        }
      }
    });
  }
  int answered = 0;
  for (std::uint16_t i = 0; i < 30; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));  // the PLC is the idlest by far
    plc.send_bytes(read_input_frame(i, 1, 1));
    if (plc.recv_adu(reply_wait_ms) == adu(i, 0, 5, 1, {4, 2, 0x12, 0x34})) ++answered;
  }
  stop = true;
  for (auto& t : pollers) t.join();
  CHECK(answered == 30);
  const auto st = f.server->stats();
  MESSAGE("pollers: " << poller_replies.load() << " replies; closed to make room " << st.closed_full
                      << ", newcomers refused " << st.refused_full);
  CHECK(st.closed_full + st.refused_full > 0);  // the cap was reached and enforced
  CHECK(st.open <= 16);
}

TEST_CASE("slots kept for the allow-list: pollers that fill the rest cannot take them, a PLC arriving late can") {
  ModbusServerConfig c = plc_listed(6);
  c.min_idle_to_replace_ns = ns_from_ms(60'000);  // every poller counts as in use, however slow the machine
  Fixture f(c);
  std::vector<std::unique_ptr<TcpClient>> pollers;
  for (std::uint16_t i = 0; i < 4; ++i) {  // all the slots not kept for the allow-list
    pollers.push_back(std::make_unique<TcpClient>(f.port(), "127.0.0.2"));
    pollers.back()->send_bytes(read_input_frame(i, 1, 1));
    expect_good_reply(*pollers.back(), i);
  }
  TcpClient fifth(f.port(), "127.0.0.3");  // another address, a free slot in sight: still refused
  CHECK(fifth.closed_within(reply_wait_ms));
  CHECK(f.server->stats().refused_full == 1);
  std::vector<std::unique_ptr<TcpClient>> plc;
  for (std::uint16_t i = 0; i < 3; ++i) {  // two kept slots, then a third that must make room
    plc.push_back(std::make_unique<TcpClient>(f.port(), "127.0.0.1"));
    plc.back()->send_bytes(read_input_frame(static_cast<std::uint16_t>(20 + i), 1, 1));
    expect_good_reply(*plc.back(), static_cast<std::uint16_t>(20 + i));
  }
  const auto st = f.server->stats();
  CHECK(st.closed_full == 1);  // the third PLC connection replaced a poller, never a PLC's
  CHECK(st.refused_full == 1);
  int pollers_closed = 0;
  for (std::uint16_t i = 0; i < 4; ++i) {
    pollers[i]->send_bytes(read_input_frame(static_cast<std::uint16_t>(30 + i), 1, 1));
    if (pollers[i]->recv_adu(reply_wait_ms).size() != 11) ++pollers_closed;
  }
  CHECK(pollers_closed == 1);
  for (std::uint16_t i = 0; i < 3; ++i) {
    plc[i]->send_bytes(read_input_frame(static_cast<std::uint16_t>(40 + i), 1, 1));
    expect_good_reply(*plc[i], static_cast<std::uint16_t>(40 + i));
  }
}

TEST_CASE("an address at its cap replaces its own idlest connection, not another address's") {
  ModbusServerConfig c;
  c.max_connections_per_address = 3;
  c.min_idle_to_replace_ns = 0;
  Fixture f(c);
  TcpClient other(f.port(), "127.0.0.20");  // idle the longest of all
  other.send_bytes(read_input_frame(1, 1, 1));
  expect_good_reply(other, 1);
  std::vector<std::unique_ptr<TcpClient>> same;
  for (std::uint16_t i = 0; i < 3; ++i) {
    same.push_back(std::make_unique<TcpClient>(f.port(), "127.0.0.21"));
    same.back()->send_bytes(read_input_frame(i, 1, 1));
    expect_good_reply(*same.back(), i);
  }
  TcpClient fourth(f.port(), "127.0.0.21");
  fourth.send_bytes(read_input_frame(9, 1, 1));
  expect_good_reply(fourth, 9);
  CHECK(same[0]->closed_within(reply_wait_ms));
  other.send_bytes(read_input_frame(2, 1, 1));
  expect_good_reply(other, 2);
  CHECK(f.server->stats().closed_full == 1);
}

TEST_CASE("out of descriptors, the server pauses accepting instead of spinning, and recovers") {
  ModbusServerConfig c;
  c.accept_backoff_ns = ns_from_ms(50);
  Fixture f(c);
  TcpClient served(f.port());
  served.send_bytes(read_input_frame(100, 1, 1));
  expect_good_reply(served, 100);  // accepted before the limit drops
  // A socket made before the limit drops, so that only the server's accept() lacks a descriptor.
  auto waiting = std::make_unique<TcpClient>(f.port(), nullptr, /*connect=*/false);
  rlimit saved{};
  REQUIRE(getrlimit(RLIMIT_NOFILE, &saved) == 0);
  const int next_fd = ::open("/dev/null", O_RDONLY | O_CLOEXEC);
  REQUIRE(next_fd >= 0);
  ::close(next_fd);
  rlimit low = saved;
  low.rlim_cur = static_cast<rlim_t>(next_fd);  // no descriptor can be made now
  REQUIRE(setrlimit(RLIMIT_NOFILE, &low) == 0);
  const auto t0 = std::chrono::steady_clock::now();
  waiting->connect_now();
  std::this_thread::sleep_for(std::chrono::milliseconds(400));
  const double paused_ms = ms_since(t0);
  for (std::uint16_t i = 0; i < 5; ++i) {  // the connections it has are served meanwhile
    served.send_bytes(read_input_frame(i, 1, 1));
    expect_good_reply(served, i);
  }
  const auto during = f.server->stats();
  REQUIRE(setrlimit(RLIMIT_NOFILE, &saved) == 0);
  MESSAGE("accept failures in " << paused_ms << " ms out of descriptors: " << during.accept_failures);
  CHECK(during.accept_failures >= 1);
  // One attempt per backoff period (50 ms), with slack; a spinning loop makes thousands.
  CHECK(during.accept_failures <= static_cast<std::uint64_t>(paused_ms / 50.0) + 3);
  waiting->send_bytes(read_input_frame(7, 1, 1));
  expect_good_reply(*waiting, 7);
  CHECK(f.server->stats().accepted == 2);
}

TEST_CASE("at the cap, clients in use are kept and the newcomer is refused") {
  ModbusServerConfig c;
  c.max_connections = 4;  // min_idle_to_replace_ns: 1 s by default
  Fixture f(c);
  std::vector<std::unique_ptr<TcpClient>> cs;
  for (std::uint16_t i = 0; i < 4; ++i) {
    cs.push_back(std::make_unique<TcpClient>(f.port()));
    cs.back()->send_bytes(read_input_frame(i, 1, 1));
    expect_good_reply(*cs.back(), i);
  }
  TcpClient newcomer(f.port());
  CHECK(newcomer.closed_within(reply_wait_ms));
  for (std::uint16_t i = 0; i < 4; ++i) {
    cs[i]->send_bytes(read_input_frame(static_cast<std::uint16_t>(10 + i), 1, 1));
    expect_good_reply(*cs[i], static_cast<std::uint16_t>(10 + i));
  }
  CHECK(f.server->stats().refused_full == 1);
  CHECK(f.server->stats().closed_full == 0);
}
