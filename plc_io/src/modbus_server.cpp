#include "plc_io/modbus_server.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>
#include <map>
#include <optional>

#include "plc_io/log.hpp"
#include "plc_io/modbus_session.hpp"

namespace plc_io {
namespace {

constexpr std::size_t tx_limit_bytes = 64 * 1024;  // a client that sends but never reads is closed
constexpr int max_wait_ms = 50;
constexpr int max_accepts_per_wakeup = 8;

TimeNs mono_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<TimeNs>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

std::string errno_text(const std::string& what) { return what + ": " + std::strerror(errno); }

std::optional<in_addr_t> parse_ipv4(const std::string& text) {
  in_addr addr{};
  if (inet_pton(AF_INET, text.c_str(), &addr) != 1) return std::nullopt;
  return addr.s_addr;
}

std::string peer_text(const sockaddr_in& peer) {
  char buf[INET_ADDRSTRLEN] = {};
  inet_ntop(AF_INET, &peer.sin_addr, buf, sizeof buf);
  return std::string(buf) + ":" + std::to_string(ntohs(peer.sin_port));
}

struct Connection {
  int fd = -1;
  in_addr_t addr = 0;
  std::string peer;             // "a.b.c.d:port", for the log
  bool listed = false;          // on the write allow-list
  bool writes_allowed = false;
  bool refusal_logged = false;  // the first write the map refused is logged, the rest counted
  std::unique_ptr<ModbusSession> session;
  TimeNs request_started = -1;  // first byte of the request being received; -1: none
  TimeNs last_activity = 0;
  bool want_out = false;        // EPOLLOUT registered (a reply is waiting for socket space)
};

using Connections = std::map<int, Connection>;

// epoll_ctl, checked: false (and errno) when the kernel refused.
bool epoll_set(int epoll_fd, int op, int fd, std::uint32_t events) {
  epoll_event ev{};
  ev.events = events;
  ev.data.fd = fd;
  return epoll_ctl(epoll_fd, op, fd, op == EPOLL_CTL_DEL ? nullptr : &ev) == 0;
}

void set_keepalive(int fd, const ModbusServerConfig& c) {
  const int on = 1;
  setsockopt(fd, SOL_SOCKET, SO_KEEPALIVE, &on, sizeof on);
  setsockopt(fd, IPPROTO_TCP, TCP_KEEPIDLE, &c.keepalive_idle_s, sizeof c.keepalive_idle_s);
  setsockopt(fd, IPPROTO_TCP, TCP_KEEPINTVL, &c.keepalive_interval_s, sizeof c.keepalive_interval_s);
  setsockopt(fd, IPPROTO_TCP, TCP_KEEPCNT, &c.keepalive_count, sizeof c.keepalive_count);
  setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &on, sizeof on);
}

void close_conn(Connections& conns, int epoll_fd, int fd) {
  epoll_set(epoll_fd, EPOLL_CTL_DEL, fd, 0);  // a failure here changes nothing: close() drops it too
  ::close(fd);
  conns.erase(fd);
}

// True when a request (or part of one) waits in the socket, not yet read by the loop.
bool data_waiting(int fd) {
  std::uint8_t b = 0;
  return recv(fd, &b, 1, MSG_PEEK | MSG_DONTWAIT) > 0;
}

// Which connection makes room among those `eligible`. One that never sent a request may always
// go (a flood of silent connects must not push out a PLC that polls slowly); one in use only once
// it has been idle for `min_idle` (busy clients are kept: the newcomer is refused instead), unless
// `force` (an allow-listed newcomer): then any, the busiest last. One whose request is waiting to
// be read is busy.
template <class Pred>
std::optional<int> pick_victim(const Connections& conns, TimeNs now, TimeNs min_idle, bool force, Pred eligible) {
  std::optional<int> best;
  int best_rank = 0;
  TimeNs best_activity = 0;
  for (const auto& [fd, c] : conns) {
    if (!eligible(c)) continue;
    const bool waiting = data_waiting(fd);
    const bool silent = !waiting && c.session->answered() == 0;
    const bool idle = !waiting && now - c.last_activity >= min_idle;
    const int rank = silent ? 0 : idle ? 1 : waiting ? 3 : 2;
    if (rank >= 2 && !force) continue;
    if (!best || rank < best_rank || (rank == best_rank && c.last_activity < best_activity)) {
      best = fd;
      best_rank = rank;
      best_activity = c.last_activity;
    }
  }
  return best;
}

struct Room {
  bool admit = true;
  std::optional<int> victim;  // to close first
};

// A newcomer only ever replaces a connection of its own kind: the same address's when that
// address is at its cap, else one not on the allow-list; an allow-listed newcomer replaces one
// not on the list whatever it does, and an idle allow-listed one when nothing else is left.
Room make_room(const Connections& conns, in_addr_t addr, bool listed, bool have_list,
               const ModbusServerConfig& cfg, TimeNs now) {
  const auto same = [&](const Connection& c) { return c.addr == addr; };
  const auto unlisted = [](const Connection& c) { return !c.listed; };
  const auto any = [](const Connection&) { return true; };
  const TimeNs idle = cfg.min_idle_to_replace_ns;
  auto room = [](std::optional<int> victim) { return Room{victim.has_value(), victim}; };
  const auto n_same = static_cast<std::size_t>(
      std::count_if(conns.begin(), conns.end(), [&](const auto& kv) { return same(kv.second); }));
  if (n_same >= cfg.max_connections_per_address) return room(pick_victim(conns, now, idle, false, same));
  const std::size_t total = conns.size();
  if (listed) {
    if (total < cfg.max_connections) return {};
    if (auto v = pick_victim(conns, now, idle, true, unlisted)) return {true, v};
    return room(pick_victim(conns, now, idle, false, any));
  }
  const std::size_t reserved = have_list ? cfg.reserved_for_allow_list : 0;
  const auto n_unlisted = static_cast<std::size_t>(
      std::count_if(conns.begin(), conns.end(), [&](const auto& kv) { return unlisted(kv.second); }));
  if (total < cfg.max_connections && n_unlisted < cfg.max_connections - reserved) return {};
  return room(pick_victim(conns, now, idle, false, unlisted));
}

}  // namespace

bool is_loopback(const std::string& ipv4) {
  const auto a = parse_ipv4(ipv4);
  return a && (ntohl(*a) >> 24) == 127;  // 127.0.0.0/8
}

std::string validate(const ModbusServerConfig& c) {
  if (!parse_ipv4(c.bind_address))
    return "bind_address: expected an IPv4 address, got '" + c.bind_address + "'";
  for (const auto& a : c.write_allow_list)
    if (!parse_ipv4(a)) return "write_allow_list: expected IPv4 addresses, got '" + a + "'";
  if (c.writes == WritePolicy::allow_list && c.write_allow_list.empty() && !is_loopback(c.bind_address))
    return "writes: a server bound to " + c.bind_address +
           " (not loopback) with no write_allow_list would let anyone who reaches the port write "
           "to the cell; expected the PLC's address in write_allow_list, or writes: any (or none) "
           "said explicitly";
  if (c.max_connections < 1) return "max_connections: expected at least 1";
  if (c.max_connections_per_address < 1) return "max_connections_per_address: expected at least 1";
  if (!c.write_allow_list.empty() && c.reserved_for_allow_list >= c.max_connections)
    return "reserved_for_allow_list: expected fewer than max_connections (" +
           std::to_string(c.max_connections) + ")";
  if (c.request_timeout_ns <= 0) return "request_timeout_ms: expected a positive time";
  if (c.min_idle_to_replace_ns < 0) return "min_idle_to_replace_ms: expected 0 or more";
  if (c.accept_backoff_ns <= 0) return "accept_backoff_ms: expected a positive time";
  return "";
}

struct ModbusServer::Loop {
  int listen_fd = -1, epoll_fd = -1, stop_fd = -1;
  std::vector<in_addr_t> allow_list;
  modbus::RequestPolicy policy_rw, policy_ro;
  Connections conns;
  ModbusServerStats stats;  // guarded by ModbusServer::map_mutex_
  std::atomic<bool> running{false};
  TimeNs accept_paused_until = -1;  // -1: accepting
  std::uint64_t accept_failures_in_pause = 0;
  std::shared_ptr<spdlog::logger> log = logger("modbus");

  ~Loop() {
    for (auto& [fd, c] : conns) ::close(fd);
    for (int fd : {listen_fd, epoll_fd, stop_fd})
      if (fd >= 0) ::close(fd);
  }
};

// Executes one checked request on the map under its lock, and logs what the PLC changed.
class ModbusServer::Handler final : public RequestHandler {
 public:
  Handler(ModbusServer& server, Connection& conn) : s_(server), c_(conn) {}
  std::size_t execute(const modbus::Request& request,
                      std::span<std::uint8_t, modbus::max_adu_bytes> reply) override {
    bool inhibit_before = false, inhibit_after = false;
    std::size_t n = 0;
    {
      std::lock_guard lock(s_.map_mutex_);
      inhibit_before = s_.map_.reject_inhibit_requested();
      n = s_.map_.execute(request, s_.clock_.now(), reply);
      inhibit_after = s_.map_.reject_inhibit_requested();
    }
    auto& log = *s_.loop_->log;
    if (inhibit_before != inhibit_after)
      log.warn("reject inhibit {} by {}: {}", inhibit_after ? "set" : "cleared", c_.peer,
               inhibit_after ? "no reject will fire until it is cleared" : "rejects fire again");
    if ((reply[7] & 0x80) != 0 && !c_.refusal_logged) {
      c_.refusal_logged = true;  // the rest are counted (input 80), not logged: a flood stays quiet
      log.warn("write from {} to holding {} (x{}) refused with exception {:02X} (belt speed must be "
               "one function 16 of both registers, finite, in (0, max])",
               c_.peer, request.address, request.quantity, reply[8]);
    }
    return n;
  }

 private:
  ModbusServer& s_;
  Connection& c_;
};

ModbusServer::ModbusServer(ModbusServerConfig config, const Clock& clock)
    : config_(std::move(config)), clock_(clock), map_(config_.map, clock.now()),
      loop_(std::make_unique<Loop>()) {}

ModbusServer::~ModbusServer() { stop(); }

IoStatus ModbusServer::start() {
  if (auto e = validate(config_); !e.empty()) return IoStatus::fail(IoCode::config, e);
  auto& l = *loop_;
  for (const auto& a : config_.write_allow_list) l.allow_list.push_back(*parse_ipv4(a));
  l.policy_rw = map_.policy(config_.writes != WritePolicy::none);
  l.policy_ro = map_.policy(false);
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_port = htons(config_.port);
  sa.sin_addr.s_addr = *parse_ipv4(config_.bind_address);
  l.listen_fd = socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (l.listen_fd < 0) return IoStatus::fail(IoCode::unavailable, errno_text("socket"));
  const int on = 1;
  setsockopt(l.listen_fd, SOL_SOCKET, SO_REUSEADDR, &on, sizeof on);
  if (bind(l.listen_fd, reinterpret_cast<sockaddr*>(&sa), sizeof sa) != 0)
    return IoStatus::fail(IoCode::unavailable,
                          errno_text("bind " + config_.bind_address + ":" + std::to_string(config_.port)));
  if (listen(l.listen_fd, 64) != 0) return IoStatus::fail(IoCode::unavailable, errno_text("listen"));
  socklen_t len = sizeof sa;
  getsockname(l.listen_fd, reinterpret_cast<sockaddr*>(&sa), &len);
  bound_port_ = ntohs(sa.sin_port);
  l.epoll_fd = epoll_create1(EPOLL_CLOEXEC);
  l.stop_fd = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (l.epoll_fd < 0 || l.stop_fd < 0) return IoStatus::fail(IoCode::unavailable, errno_text("epoll/eventfd"));
  for (int fd : {l.listen_fd, l.stop_fd})
    if (!epoll_set(l.epoll_fd, EPOLL_CTL_ADD, fd, EPOLLIN))
      return IoStatus::fail(IoCode::unavailable, errno_text("epoll_ctl"));
  l.running = true;
  thread_ = std::thread([this] { run(); });
  l.log->debug("serving {}:{}, writes: {}", config_.bind_address, bound_port_,
              config_.writes == WritePolicy::none ? "none (read-only)"
              : config_.writes == WritePolicy::any ? "any client"
              : l.allow_list.empty()               ? "loopback clients"
                                                   : std::to_string(l.allow_list.size()) + " listed address(es)");
  if (config_.thread_priority > 0) {
    sched_param sp{};
    sp.sched_priority = config_.thread_priority;
    if (pthread_setschedparam(thread_.native_handle(), SCHED_FIFO, &sp) != 0)
      return IoStatus::fail(IoCode::config, "thread_priority: SCHED_FIFO " + std::to_string(config_.thread_priority) +
                                                " not allowed (needs CAP_SYS_NICE); the server runs at normal priority");
  }
  return IoStatus::success();
}

void ModbusServer::stop() {
  if (!thread_.joinable()) return;
  loop_->running = false;
  const std::uint64_t one = 1;
  [[maybe_unused]] auto n = write(loop_->stop_fd, &one, sizeof one);
  thread_.join();
}

void ModbusServer::publish(const CellSnapshot& snapshot, std::span<const InspectionResult> new_results) {
  const TimeNs now = clock_.now();
  std::lock_guard lock(map_mutex_);
  map_.publish(snapshot, new_results, now);
}

PlcCommands ModbusServer::take_commands() {
  const TimeNs now = clock_.now();
  std::lock_guard lock(map_mutex_);
  return map_.take_commands(now);
}

void ModbusServer::report_recipe_change(bool ok) {
  std::lock_guard lock(map_mutex_);
  map_.report_recipe_change(ok);
}

ModbusServerStats ModbusServer::stats() const {
  std::lock_guard lock(map_mutex_);
  return loop_->stats;
}

// ---- the loop (runs on thread_) ----
namespace {

// Sends what is queued; false when the connection must be closed.
bool flush(Connection& c, int epoll_fd) {
  auto& tx = c.session->tx();
  while (!tx.empty()) {
    const ssize_t n = send(c.fd, tx.data(), tx.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK) break;
      if (errno == EINTR) continue;
      return false;
    }
    tx.erase(tx.begin(), tx.begin() + n);
  }
  if (c.want_out != !tx.empty()) {  // only when the interest changes: one syscall less per reply
    c.want_out = !tx.empty();
    const std::uint32_t events = EPOLLIN | EPOLLRDHUP | (c.want_out ? static_cast<std::uint32_t>(EPOLLOUT) : 0u);
    if (!epoll_set(epoll_fd, EPOLL_CTL_MOD, c.fd, events)) return false;  // could never be woken
  }
  return tx.size() <= tx_limit_bytes;
}

}  // namespace

void ModbusServer::admit(int fd, const sockaddr_in& peer) {
  auto& l = *loop_;
  const in_addr_t addr = peer.sin_addr.s_addr;
  if (l.conns.size() >= std::min(config_.max_connections, config_.max_connections_per_address)) {
    // Near a limit: connections whose peers hung up (not yet seen by the loop) go first.
    std::vector<pollfd> fds;
    for (const auto& kv : l.conns) fds.push_back({kv.first, POLLRDHUP, 0});
    if (::poll(fds.data(), fds.size(), 0) > 0)
      for (const auto& p : fds)
        if (p.revents & (POLLRDHUP | POLLHUP | POLLERR)) close_conn(l.conns, l.epoll_fd, p.fd);
  }
  const bool have_list = !l.allow_list.empty();
  const bool listed = have_list && std::find(l.allow_list.begin(), l.allow_list.end(), addr) != l.allow_list.end();
  const Room room = make_room(l.conns, addr, listed, have_list, config_, mono_ns());
  if (!room.admit) {
    {
      std::lock_guard lock(map_mutex_);  // counted before the close, as a victim is
      ++l.stats.refused_full;
    }
    ::close(fd);
    return;
  }
  if (room.victim) {
    {
      std::lock_guard lock(map_mutex_);  // counted before the close, as in expire()
      ++l.stats.closed_full;
    }
    close_conn(l.conns, l.epoll_fd, *room.victim);
  }
  if (!epoll_set(l.epoll_fd, EPOLL_CTL_ADD, fd, EPOLLIN | EPOLLRDHUP)) {
    l.log->error("epoll_ctl add for {}: {}; connection closed", peer_text(peer), std::strerror(errno));
    ::close(fd);
    return;
  }
  set_keepalive(fd, config_);
  Connection& c = l.conns[fd];
  c.fd = fd;
  c.addr = addr;
  c.peer = peer_text(peer);
  c.listed = listed;
  c.writes_allowed = config_.writes == WritePolicy::any ||
                     (config_.writes == WritePolicy::allow_list && (listed || !have_list));
  c.session = std::make_unique<ModbusSession>(c.writes_allowed ? l.policy_rw : l.policy_ro);
  c.last_activity = mono_ns();
  std::lock_guard lock(map_mutex_);
  ++l.stats.accepted;
}

void ModbusServer::accept_all() {
  auto& l = *loop_;
  // A few per wakeup: the listening socket stays readable (level-triggered), and the requests of
  // the connections already open are served between batches, however fast clients reconnect.
  for (int batch = 0; batch < max_accepts_per_wakeup; ++batch) {
    sockaddr_in peer{};
    socklen_t len = sizeof peer;
    const int fd = accept4(l.listen_fd, reinterpret_cast<sockaddr*>(&peer), &len, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd >= 0) {
      admit(fd, peer);
      continue;
    }
    if (errno == EINTR || errno == ECONNABORTED || errno == EPROTO) continue;
    if (errno == EAGAIN || errno == EWOULDBLOCK) return;
    // Out of descriptors or memory (EMFILE, ENFILE, ENOBUFS, ENOMEM): the connection stays queued
    // and the socket readable, so accepting is paused instead of spinning on it.
    const int err = errno;
    {
      std::lock_guard lock(map_mutex_);
      ++l.stats.accept_failures;
    }
    if (l.accept_failures_in_pause++ == 0)
      l.log->error("accept: {}; new connections wait ({} open)", std::strerror(err), l.conns.size());
    if (epoll_set(l.epoll_fd, EPOLL_CTL_DEL, l.listen_fd, 0) || errno == ENOENT)
      l.accept_paused_until = mono_ns() + config_.accept_backoff_ns;
    return;
  }
}

void ModbusServer::run() {
  pthread_setname_np(pthread_self(), "modbus-server");
  auto& l = *loop_;
  std::array<epoll_event, 64> events{};

  auto on_readable = [&](Connection& c) {
    const TimeNs now = mono_ns();
    const auto space = c.session->free_space();
    const ssize_t n = recv(c.fd, space.data(), space.size(), MSG_DONTWAIT);
    if (n == 0) return false;
    if (n < 0) return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR;
    c.last_activity = now;
    Handler handler(*this, c);
    SessionEvents ev;
    const bool framed = c.session->received(static_cast<std::size_t>(n), handler, ev);
    {
      std::lock_guard lock(map_mutex_);
      l.stats.requests += ev.requests;
      l.stats.exceptions += ev.exceptions;
      l.stats.discarded += ev.discarded;
      if (ev.framing_lost) ++l.stats.closed_framing;
    }
    const bool consumed = ev.requests + ev.exceptions + ev.discarded > 0;
    if (!c.session->partial()) c.request_started = -1;
    else if (consumed || c.request_started < 0) c.request_started = now;
    const bool flushed = flush(c, l.epoll_fd);  // answers before a framing error still go out
    return framed && flushed;
  };

  auto expire = [&](TimeNs now) {
    int wait_ms = max_wait_ms;
    std::vector<int> doomed;
    for (auto& [fd, c] : l.conns) {
      if (c.request_started >= 0) {
        const TimeNs left = c.request_started + config_.request_timeout_ns - now;
        if (left <= 0) doomed.push_back(fd);
        else wait_ms = std::min(wait_ms, static_cast<int>(left / 1'000'000) + 1);
      }
      if (config_.idle_timeout_ns > 0 && now - c.last_activity > config_.idle_timeout_ns)
        doomed.push_back(fd);
    }
    std::sort(doomed.begin(), doomed.end());
    doomed.erase(std::unique(doomed.begin(), doomed.end()), doomed.end());
    for (int fd : doomed) {
      {
        // Counted before the close, so whoever sees the connection closed also sees it counted.
        std::lock_guard lock(map_mutex_);
        ++l.stats.closed_timeout;
      }
      close_conn(l.conns, l.epoll_fd, fd);
    }
    return wait_ms;
  };

  auto resume_accepting = [&](TimeNs now) {
    if (l.accept_paused_until < 0) return max_wait_ms;
    if (now < l.accept_paused_until)
      return static_cast<int>((l.accept_paused_until - now) / 1'000'000) + 1;
    if (!epoll_set(l.epoll_fd, EPOLL_CTL_ADD, l.listen_fd, EPOLLIN) && errno != EEXIST) {
      l.accept_paused_until = now + config_.accept_backoff_ns;  // try again later
      return max_wait_ms;
    }
    l.accept_paused_until = -1;
    accept_all();  // clears the pause record when it succeeds, or pauses again
    if (l.accept_paused_until < 0 && l.accept_failures_in_pause > 0) {
      l.log->info("accept: accepting again after {} failed attempts", l.accept_failures_in_pause);
      l.accept_failures_in_pause = 0;
    }
    return max_wait_ms;
  };

  int wait_ms = max_wait_ms;
  while (l.running) {
    const int n = epoll_wait(l.epoll_fd, events.data(), static_cast<int>(events.size()), wait_ms);
    for (int i = 0; i < n; ++i) {
      const int fd = events[i].data.fd;
      if (fd == l.stop_fd) continue;
      if (fd == l.listen_fd) {
        accept_all();
        continue;
      }
      auto it = l.conns.find(fd);
      if (it == l.conns.end()) continue;
      bool keep = true;
      if (events[i].events & (EPOLLERR | EPOLLHUP)) keep = false;
      if (keep && (events[i].events & EPOLLOUT)) keep = flush(it->second, l.epoll_fd);
      if (keep && (events[i].events & (EPOLLIN | EPOLLRDHUP))) keep = on_readable(it->second);
      if (!keep) close_conn(l.conns, l.epoll_fd, fd);
    }
    const TimeNs now = mono_ns();
    wait_ms = std::min(expire(now), resume_accepting(now));
    std::lock_guard lock(map_mutex_);
    l.stats.open = l.conns.size();
  }
}

}  // namespace plc_io
