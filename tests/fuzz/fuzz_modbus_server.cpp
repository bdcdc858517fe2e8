// Fuzz harness for the real Modbus TCP server: its epoll loop, accept and admission, reads, writes
// and closes, not only the request checker. The server is started once on 127.0.0.1 (a free port)
// and every input goes to it over loopback connections. The first byte and a hash of the input
// drive how: the stream's frames are dealt to 1..max_connections connections open at once (from
// distinct loopback source addresses), each connection's bytes are cut at random points into
// separate sends (TCP_NODELAY: separate segments, several requests in some), the sends of all
// connections interleave, and each connection ends one of three ways:
//   - abruptly: some of its bytes, then a reset (SO_LINGER 0), nothing checked but the server;
//   - half-closed: all its bytes, shutdown(SHUT_WR), then every reply until the server closes;
//   - open: all its bytes, its replies read, then the half-close, and nothing more may come.
// Now and then an MBAP length over the framing limit (framing lost: the server must close after
// answering what came before it) is put into the stream. Checked after every input:
//   - every checked connection got exactly one reply per complete request before any framing
//     loss, in order: a valid request's reply carries its transaction id and function (or the
//     function's exception), an exception the checker decided is byte for byte the checker's;
//   - a fresh connection still gets a valid read answered;
//   - no server counter went down, and the requests counted cover those answered.
// What to expect is computed from the stream with modbus::check_frame on the server's own policy,
// so the harness needs no knowledge of the register map's state.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "plc_io/log.hpp"
#include "plc_io/modbus_frame.hpp"
#include "plc_io/modbus_server.hpp"

namespace {

using plc_io::modbus::FrameStatus;

constexpr std::size_t max_connections = 16;
constexpr int reply_timeout_ms = 5000;  // bounds every wait; a correct server answers in microseconds

std::uint64_t inputs_seen = 0;

[[noreturn]] void fail(const std::string& what, std::span<const std::uint8_t> input) {
  std::fprintf(stderr, "fuzz_modbus_server: input %llu: %s\ninput (%zu bytes):",
               static_cast<unsigned long long>(inputs_seen), what.c_str(), input.size());
  for (std::uint8_t b : input) std::fprintf(stderr, " %02x", b);
  std::fprintf(stderr, "\n");
  std::abort();
}

struct Server {
  plc_io::SteadyClock clock;
  plc_io::ModbusServer server;
  plc_io::modbus::RequestPolicy policy;
  Server() : server(config(), clock) {
    plc_io::log_sinks()->set_sinks({});  // refused writes and inhibit changes are expected here
    if (auto st = server.start(); !st.ok()) {
      std::fprintf(stderr, "fuzz_modbus_server: start: %s\n", st.message.c_str());
      std::exit(1);
    }
    policy = plc_io::PlcMap(config().map, 0).policy(true);  // loopback clients may write
  }
  static plc_io::ModbusServerConfig config() {
    plc_io::ModbusServerConfig c;
    c.port = 0;
    c.max_connections = max_connections;
    c.max_connections_per_address = max_connections;
    // A loaded machine (or a sanitizer) may pause the client between two pieces of a request for
    // longer than a real deadline; the deadline is not what this harness tests.
    c.request_timeout_ns = plc_io::ns_from_s(30);
    return c;
  }
};

Server& server() {
  static Server s;
  return s;
}

// One expected reply: the transaction id and function of a valid request, or the checker's bytes.
struct Expected {
  std::uint16_t tid = 0;
  std::uint8_t function = 0;
  std::vector<std::uint8_t> exact;  // non-empty: the reply must be exactly this
};

// The frames of one connection's byte stream as the server must see them.
struct Plan {
  std::vector<Expected> replies;
  bool framing_lost = false;
};

Plan expect(std::span<const std::uint8_t> stream, const plc_io::modbus::RequestPolicy& policy) {
  Plan p;
  while (!stream.empty()) {
    const auto r = plc_io::modbus::check_frame(stream, policy);
    if (r.status == FrameStatus::incomplete) break;
    if (r.status == FrameStatus::close) {
      p.framing_lost = true;
      break;
    }
    if (r.status == FrameStatus::request)
      p.replies.push_back({r.request.transaction_id, static_cast<std::uint8_t>(r.request.function), {}});
    else if (r.status == FrameStatus::exception)
      p.replies.push_back({0, 0, std::vector<std::uint8_t>(r.reply.begin(), r.reply.end())});
    stream = stream.subspan(r.consumed);
  }
  return p;
}

// Cuts a stream at frame boundaries (as the checker frames it); the rest after the last complete
// frame, or from a framing loss on, is one piece.
std::vector<std::span<const std::uint8_t>> frames(std::span<const std::uint8_t> stream,
                                                  const plc_io::modbus::RequestPolicy& policy) {
  std::vector<std::span<const std::uint8_t>> out;
  while (!stream.empty()) {
    const auto r = plc_io::modbus::check_frame(stream, policy);
    const std::size_t n = (r.status == FrameStatus::incomplete || r.status == FrameStatus::close)
                              ? stream.size() : r.consumed;
    out.push_back(stream.first(n));
    stream = stream.subspan(n);
  }
  return out;
}

enum class Ending { abrupt, half_closed, open };

struct Client {
  int fd = -1;
  Ending ending = Ending::open;
  std::vector<std::uint8_t> bytes;
  std::vector<std::size_t> cuts;  // ascending ends of the pieces sent one by one
  std::size_t pieces_sent = 0;
  std::size_t abrupt_after = 0;   // abrupt: pieces sent before the reset
  std::vector<std::uint8_t> rx;
  bool eof = false;
  bool reset = false;  // the server reset the connection (it closed with our bytes unread)
};

std::uint32_t source_counter = 0;

int connect_from_fresh_source(std::uint16_t port) {
  // 127.0.x.y, a new source address each time: the client ports left in TIME_WAIT by a million
  // inputs spread over many addresses instead of exhausting one address's ports.
  const std::uint32_t k = source_counter++ % (250u * 250u);
  sockaddr_in from{};
  from.sin_family = AF_INET;
  from.sin_addr.s_addr = htonl((127u << 24) | ((1 + k / 250) << 8) | (1 + k % 250));
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(port);
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  const int fd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return -1;
  const int on = 1;
  setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &on, sizeof on);
  if (bind(fd, reinterpret_cast<sockaddr*>(&from), sizeof from) != 0 ||
      connect(fd, reinterpret_cast<sockaddr*>(&to), sizeof to) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

void send_all(int fd, std::span<const std::uint8_t> b) {
  while (!b.empty()) {
    const ssize_t n = ::send(fd, b.data(), b.size(), MSG_NOSIGNAL);
    if (n <= 0) return;  // the server closed (framing lost): what it answered is checked
    b = b.subspan(static_cast<std::size_t>(n));
  }
}

void reset_close(int fd) {
  const linger l{1, 0};
  setsockopt(fd, SOL_SOCKET, SO_LINGER, &l, sizeof l);
  ::close(fd);
}

// Reads until `bytes` are in (0: until the server closes), bounded by the timeout.
bool read_until(Client& c, std::size_t bytes, const char** why) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(reply_timeout_ms);
  while (!c.eof && (bytes == 0 || c.rx.size() < bytes)) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(end - std::chrono::steady_clock::now()).count();
    pollfd p{c.fd, POLLIN, 0};
    if (left <= 0 || poll(&p, 1, static_cast<int>(left)) <= 0) {
      *why = "timed out waiting for the server";
      return false;
    }
    std::array<std::uint8_t, 4096> buf{};
    const ssize_t n = ::recv(c.fd, buf.data(), buf.size(), 0);
    if (n < 0) {
      c.reset = c.eof = true;
      *why = "connection reset by the server";
      return false;
    }
    if (n == 0) c.eof = true;
    c.rx.insert(c.rx.end(), buf.begin(), buf.begin() + n);
  }
  return true;
}

std::size_t expected_bytes(const Plan& p) {
  std::size_t n = 0;
  for (const auto& e : p.replies) n += e.exact.empty() ? 9 : e.exact.size();  // at least a header
  return n;
}

// The replies on one connection against the plan: exactly one per request, in order.
std::string check_replies(const std::vector<std::uint8_t>& rx, const Plan& plan) {
  std::size_t at = 0;
  for (std::size_t i = 0; i < plan.replies.size(); ++i) {
    const auto& e = plan.replies[i];
    if (at + 9 > rx.size()) return "reply " + std::to_string(i) + " of " + std::to_string(plan.replies.size()) + " missing";
    const std::size_t len = static_cast<std::size_t>(rx[at + 4] << 8 | rx[at + 5]);
    if (rx[at + 2] != 0 || rx[at + 3] != 0 || len < 3 || at + 6 + len > rx.size())
      return "reply " + std::to_string(i) + " is not a Modbus TCP ADU";
    const auto reply = std::span(rx).subspan(at, 6 + len);
    if (!e.exact.empty()) {
      if (!std::equal(reply.begin(), reply.end(), e.exact.begin(), e.exact.end()))
        return "reply " + std::to_string(i) + " is not the checker's exception";
    } else {
      const std::uint16_t tid = static_cast<std::uint16_t>(reply[0] << 8 | reply[1]);
      if (tid != e.tid) return "reply " + std::to_string(i) + " answers transaction " + std::to_string(tid) +
                               ", expected " + std::to_string(e.tid) + " (out of order or lost)";
      if ((reply[7] & 0x7F) != e.function) return "reply " + std::to_string(i) + " has the wrong function";
      if ((reply[7] & 0x80) != 0 && len != 3) return "reply " + std::to_string(i) + ": an exception of the wrong length";
    }
    at += reply.size();
  }
  if (at != rx.size()) return std::to_string(rx.size() - at) + " bytes after the last expected reply";
  return "";
}

std::array<std::uint64_t, 9> counters(const plc_io::ModbusServerStats& s) {
  return {s.accepted, s.closed_full, s.closed_timeout, s.closed_framing, s.refused_full,
          s.accept_failures, s.requests, s.exceptions, s.discarded};
}

// A fresh connection's read of input register 0 is answered.
std::string fresh_read_answered(std::uint16_t port) {
  Client c;
  c.fd = connect_from_fresh_source(port);
  if (c.fd < 0) return "fresh connection: connect failed";
  const std::array<std::uint8_t, 12> read = {0x7A, 0x5E, 0, 0, 0, 6, 1, 4, 0, 0, 0, 1};
  send_all(c.fd, read);
  const char* why = "";
  const bool got = read_until(c, 11, &why);
  ::close(c.fd);
  if (!got) return std::string("fresh connection: ") + why;
  if (c.rx.size() != 11 || c.rx[0] != 0x7A || c.rx[1] != 0x5E || c.rx[7] != 4 || c.rx[8] != 2)
    return "fresh connection: the read of input 0 was not answered with one register";
  return "";
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ++inputs_seen;
  if (size < 1) return 0;
  const auto input = std::span(data, size);
  Server& s = server();
  const auto before = counters(s.server.stats());

  std::uint64_t h = 1469598103934665603ull;  // FNV-1a of the input: the same input, the same run
  for (std::uint8_t b : input) h = (h ^ b) * 1099511628211ull;
  std::mt19937_64 rng(h);
  const std::uint8_t mode = data[0];

  std::vector<std::uint8_t> stream(data + 1, data + size);
  if ((mode & 0x30) == 0x30) {  // an MBAP length past the framing limit, somewhere
    const auto len = static_cast<std::uint16_t>(plc_io::modbus::max_framed_mbap_length + 1 + rng() % 0xFE00);
    const std::array<std::uint8_t, 8> bad = {0x0B, 0xAD, 0, 0, static_cast<std::uint8_t>(len >> 8),
                                             static_cast<std::uint8_t>(len), 1, 3};
    stream.insert(stream.begin() + static_cast<std::ptrdiff_t>(rng() % (stream.size() + 1)), bad.begin(), bad.end());
  }

  const std::size_t n_clients = (mode & 0xC0) == 0xC0 ? 1 + rng() % max_connections : 1 + rng() % 3;
  std::vector<Client> clients(n_clients);
  for (auto f : frames(stream, s.policy)) {
    auto& b = clients[rng() % n_clients].bytes;
    b.insert(b.end(), f.begin(), f.end());
  }
  for (auto& c : clients) {
    const auto e = rng() % 8;
    c.ending = e == 0 ? Ending::abrupt : e < 4 ? Ending::half_closed : Ending::open;
    const std::size_t pieces = 1 + rng() % 6;
    for (std::size_t k = 1; k < pieces && !c.bytes.empty(); ++k) c.cuts.push_back(1 + rng() % c.bytes.size());
    c.cuts.push_back(c.bytes.size());
    std::sort(c.cuts.begin(), c.cuts.end());
    c.abrupt_after = rng() % (c.cuts.size() + 1);
    c.fd = connect_from_fresh_source(s.server.port());
    if (c.fd < 0) fail("connect failed (client " + std::to_string(&c - clients.data()) + ")", input);
  }

  // The pieces of every connection interleaved; an abrupt one is reset part-way.
  for (std::size_t left = n_clients; left > 0;) {
    auto& c = clients[rng() % n_clients];
    const std::size_t limit = c.ending == Ending::abrupt ? c.abrupt_after : c.cuts.size();
    if (c.fd < 0 || c.pieces_sent > limit) continue;
    if (c.pieces_sent == limit) {
      if (c.ending == Ending::abrupt) {
        reset_close(c.fd);
        c.fd = -1;
      } else if (c.ending == Ending::half_closed) {
        shutdown(c.fd, SHUT_WR);
      }
      ++c.pieces_sent;
      --left;
      continue;
    }
    const std::size_t from = c.pieces_sent == 0 ? 0 : c.cuts[c.pieces_sent - 1];
    send_all(c.fd, std::span(c.bytes).subspan(from, c.cuts[c.pieces_sent] - from));
    ++c.pieces_sent;
  }

  std::uint64_t answered = 0;
  for (std::size_t i = 0; i < n_clients; ++i) {
    auto& c = clients[i];
    if (c.ending == Ending::abrupt) continue;
    const Plan plan = expect(c.bytes, s.policy);
    const char* why = "";
    const std::string who = "client " + std::to_string(i) + (c.ending == Ending::open ? " (open)" : " (half-closed)");
    const auto state = [&] {
      return " (" + std::to_string(c.bytes.size()) + " bytes sent, " + std::to_string(plan.replies.size()) +
             " replies expected" + (plan.framing_lost ? ", then a close for lost framing" : "") + ", " +
             std::to_string(c.rx.size()) + " bytes received)";
    };
    if (c.ending == Ending::open) {
      const std::size_t want = expected_bytes(plan);
      if (want > 0 && !read_until(c, want, &why) && !plan.framing_lost) fail(who + ": " + why + state(), input);
      shutdown(c.fd, SHUT_WR);
    }
    // Losing framing closes the connection with what the client sent after it unread: the kernel
    // resets it then, which is allowed, but the replies sent before must have arrived (checked).
    if (!read_until(c, 0, &why) && !(c.reset && plan.framing_lost)) fail(who + ": " + why + state(), input);
    if (auto e = check_replies(c.rx, plan); !e.empty()) fail(who + ": " + e, input);
    answered += plan.replies.size();
    ::close(c.fd);
  }

  if (auto e = fresh_read_answered(s.server.port()); !e.empty()) fail(e, input);
  const auto after = counters(s.server.stats());
  for (std::size_t k = 0; k < after.size(); ++k)
    if (after[k] < before[k]) fail("server counter " + std::to_string(k) + " went down", input);
  if ((after[6] + after[7]) - (before[6] + before[7]) < answered + 1)
    fail("the server counted fewer requests than it answered", input);
  return 0;
}
