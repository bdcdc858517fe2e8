// Several clients throw random, truncated and malformed frames at the server on loopback; every
// valid request sent between them must be answered, the server must stay up, and its memory
// must not grow.
#include <doctest/doctest.h>

#include <atomic>
#include <fstream>
#include <random>
#include <string>
#include <thread>

#include "modbus_bytes.hpp"
#include "plc_io/modbus_server.hpp"
#include "tcp_client.hpp"

using namespace plc_io;
using namespace test_modbus;

namespace {

long rss_kb() {
  std::ifstream f("/proc/self/status");
  std::string key;
  long value = 0;
  while (f >> key) {
    if (key == "VmRSS:") {
      f >> value;
      return value;
    }
    f.ignore(1 << 10, '\n');
  }
  return 0;
}

// Sanitizers keep shadow memory and quarantines: RSS says nothing about leaks there.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
constexpr bool under_sanitizer = true;
#else
constexpr bool under_sanitizer = false;
#endif

struct Tally {
  std::atomic<long> valid_sent{0}, valid_answered{0}, junk{0};
};

// A complete frame (consistent MBAP length) with random function and data: gets an exception,
// a reply, or is dropped; never desynchronises the stream.
std::vector<std::uint8_t> random_complete_frame(std::mt19937& rng, std::uint16_t tid) {
  const std::size_t pdu = 1 + rng() % 40;
  std::vector<std::uint8_t> f = {hi(tid), lo(tid), 0, static_cast<std::uint8_t>(rng() % 8 == 0 ? 1 : 0),
                                 hi(static_cast<unsigned>(pdu + 1)), lo(static_cast<unsigned>(pdu + 1)), static_cast<std::uint8_t>(rng() % 4 == 0 ? rng() : 1)};
  const std::uint8_t functions[] = {3, 4, 6, 16, 0x17, 1, 0x2B, static_cast<std::uint8_t>(rng())};
  f.push_back(functions[rng() % 8]);
  for (std::size_t i = 1; i < pdu; ++i) f.push_back(static_cast<std::uint8_t>(rng() % 3 == 0 ? 0 : rng()));
  return f;
}

void client(std::uint16_t port, int iterations, unsigned seed, Tally& t) {
  std::mt19937 rng(seed);
  auto conn = std::make_unique<TcpClient>(port);
  std::uint16_t tid = 0;
  for (int i = 0; i < iterations; ++i) {
    const auto kind = static_cast<unsigned>(rng() % 10);
    if (kind < 6) {  // malformed but complete, then a valid request behind it
      auto f = random_complete_frame(rng, 0xF000);
      const std::uint16_t good = ++tid % 0xE000;
      const auto v = req(good, 1, {4, 0, 0, 0, 56});
      f.insert(f.end(), v.begin(), v.end());
      conn->send_bytes(f);
      ++t.valid_sent;
      for (int k = 0; k < 3; ++k) {  // at most one junk reply comes first
        const auto r = conn->recv_adu(2000);
        if (r.size() >= 9 && (r[0] << 8 | r[1]) == good) {
          if (r.size() == 9 + 112 && r[12] == 0x34) ++t.valid_answered;
          break;
        }
        if (r.size() < 9) break;
      }
    } else if (kind < 8) {  // truncated, or pure noise, then hang up
      std::vector<std::uint8_t> f = kind == 6 ? req(1, 1, {16, 0, 0, 0, 2, 4, 0, 1, 0, 2})
                                              : std::vector<std::uint8_t>(rng() % 400, static_cast<std::uint8_t>(rng()));
      if (kind == 6) f.resize(rng() % f.size());
      else for (auto& b : f) b = static_cast<std::uint8_t>(rng());
      conn->send_bytes(f);
      conn = std::make_unique<TcpClient>(port);
      ++t.junk;
    } else {  // framing lost: the server closes
      conn->send_bytes(adu(1, 0, static_cast<std::uint16_t>(rng() % 2 ? 0 : 255 + rng() % 1000), 1, {3, 0}));
      CHECK(conn->closed_within(2000));
      conn = std::make_unique<TcpClient>(port);
      ++t.junk;
    }
  }
}

}  // namespace

TEST_CASE("random and truncated frames from several clients: the server stays up and answers every valid request") {
  SteadyClock clock;
  ModbusServerConfig c;
  c.port = 0;
  c.request_timeout_ns = ns_from_ms(100);
  ModbusServer server(c, clock);
  REQUIRE(server.start().ok());
  Tally warm;
  client(server.port(), 300, 99, warm);
  const long rss_before = rss_kb();
  Tally t;
  std::vector<std::thread> ts;
  for (unsigned k = 0; k < 4; ++k) ts.emplace_back([&, k] { client(server.port(), 1000, 1000 + k, t); });
  for (auto& th : ts) th.join();
  const long rss_after = rss_kb();
  CHECK(t.valid_sent > 2000);
  CHECK(t.valid_answered == t.valid_sent);
  MESSAGE("valid " << t.valid_answered.load() << "/" << t.valid_sent.load() << ", junk connections " << t.junk.load()
                   << ", RSS " << rss_before << " -> " << rss_after << " kB, closed to make room "
                   << server.stats().closed_full << ", refused " << server.stats().refused_full);
  TcpClient after(server.port());
  after.send_bytes(req(77, 1, {4, 0, 1, 0, 1}));
  CHECK(after.recv_adu(2000) == adu(77, 0, 5, 1, {4, 2, 0x12, 0x34}));
  for (int i = 0; i < 100 && server.stats().open > 1; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  CHECK(server.stats().open <= 1 + 4);  // the four clients' last connections may linger until closed
  if (!under_sanitizer) CHECK(rss_after - rss_before < 4096);
}
