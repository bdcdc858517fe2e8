#include "plc_io/modbus_server.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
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

namespace plc_io {
namespace {

constexpr std::size_t rx_capacity = 2 * modbus::max_adu_bytes;
constexpr std::size_t tx_limit_bytes = 64 * 1024;  // a client that sends but never reads is closed
constexpr int max_wait_ms = 50;

TimeNs mono_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<TimeNs>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

std::string errno_text(const char* what) { return std::string(what) + ": " + std::strerror(errno); }

struct Connection {
  int fd = -1;
  bool writes_allowed = false;
  std::array<std::uint8_t, rx_capacity> rx{};
  std::size_t rx_size = 0;
  TimeNs request_started = -1;  // first byte of the request being received; -1: none
  TimeNs last_activity = 0;
  std::uint64_t answered = 0;  // requests answered (valid or exception)
  bool want_out = false;       // EPOLLOUT registered (a reply is waiting for socket space)
  std::vector<std::uint8_t> tx;
};

void set_keepalive(int fd, const ModbusServerConfig& c) {
  const int on = 1;
  setsockopt(fd, SOL_SOCKET, SO_KEEPALIVE, &on, sizeof on);
  setsockopt(fd, IPPROTO_TCP, TCP_KEEPIDLE, &c.keepalive_idle_s, sizeof c.keepalive_idle_s);
  setsockopt(fd, IPPROTO_TCP, TCP_KEEPINTVL, &c.keepalive_interval_s, sizeof c.keepalive_interval_s);
  setsockopt(fd, IPPROTO_TCP, TCP_KEEPCNT, &c.keepalive_count, sizeof c.keepalive_count);
  setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &on, sizeof on);
}

}  // namespace

struct ModbusServer::Loop {
  int listen_fd = -1, epoll_fd = -1, stop_fd = -1;
  std::vector<in_addr_t> allow_list;
  std::map<int, Connection> conns;
  ModbusServerStats stats;  // guarded by ModbusServer::map_mutex_
  std::atomic<bool> running{false};

  ~Loop() {
    for (auto& [fd, c] : conns) ::close(fd);
    for (int fd : {listen_fd, epoll_fd, stop_fd})
      if (fd >= 0) ::close(fd);
  }
};

ModbusServer::ModbusServer(ModbusServerConfig config, const Clock& clock)
    : config_(std::move(config)), clock_(clock), map_(config_.map, clock.now()),
      loop_(std::make_unique<Loop>()) {}

ModbusServer::~ModbusServer() { stop(); }

IoStatus ModbusServer::start() {
  auto& l = *loop_;
  for (const auto& a : config_.write_allow_list) {
    in_addr addr{};
    if (inet_pton(AF_INET, a.c_str(), &addr) != 1)
      return IoStatus::fail(IoCode::config, "write_allow_list: '" + a + "' is not an IPv4 address");
    l.allow_list.push_back(addr.s_addr);
  }
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_port = htons(config_.port);
  if (inet_pton(AF_INET, config_.bind_address.c_str(), &sa.sin_addr) != 1)
    return IoStatus::fail(IoCode::config, "bind_address: '" + config_.bind_address + "' is not an IPv4 address");
  l.listen_fd = socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (l.listen_fd < 0) return IoStatus::fail(IoCode::unavailable, errno_text("socket"));
  const int on = 1;
  setsockopt(l.listen_fd, SOL_SOCKET, SO_REUSEADDR, &on, sizeof on);
  if (bind(l.listen_fd, reinterpret_cast<sockaddr*>(&sa), sizeof sa) != 0)
    return IoStatus::fail(IoCode::unavailable, errno_text(("bind " + config_.bind_address + ":" +
                                                           std::to_string(config_.port)).c_str()));
  if (listen(l.listen_fd, 64) != 0) return IoStatus::fail(IoCode::unavailable, errno_text("listen"));
  socklen_t len = sizeof sa;
  getsockname(l.listen_fd, reinterpret_cast<sockaddr*>(&sa), &len);
  bound_port_ = ntohs(sa.sin_port);
  l.epoll_fd = epoll_create1(EPOLL_CLOEXEC);
  l.stop_fd = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (l.epoll_fd < 0 || l.stop_fd < 0) return IoStatus::fail(IoCode::unavailable, errno_text("epoll/eventfd"));
  for (int fd : {l.listen_fd, l.stop_fd}) {
    epoll_event ev{};
    ev.events = EPOLLIN;
    ev.data.fd = fd;
    epoll_ctl(l.epoll_fd, EPOLL_CTL_ADD, fd, &ev);
  }
  l.running = true;
  thread_ = std::thread([this] { run(); });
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

void close_conn(std::map<int, Connection>& conns, int epoll_fd, int fd) {
  epoll_ctl(epoll_fd, EPOLL_CTL_DEL, fd, nullptr);
  ::close(fd);
  conns.erase(fd);
}

// Sends what is queued; false when the connection must be closed.
bool flush(Connection& c, int epoll_fd) {
  while (!c.tx.empty()) {
    const ssize_t n = send(c.fd, c.tx.data(), c.tx.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK) break;
      if (errno == EINTR) continue;
      return false;
    }
    c.tx.erase(c.tx.begin(), c.tx.begin() + n);
  }
  if (c.want_out != !c.tx.empty()) {  // only when the interest changes: one syscall less per reply
    c.want_out = !c.tx.empty();
    epoll_event ev{};
    ev.events = EPOLLIN | EPOLLRDHUP | (c.want_out ? static_cast<std::uint32_t>(EPOLLOUT) : 0u);
    ev.data.fd = c.fd;
    epoll_ctl(epoll_fd, EPOLL_CTL_MOD, c.fd, &ev);
  }
  return c.tx.size() <= tx_limit_bytes;
}

}  // namespace

void ModbusServer::run() {
  pthread_setname_np(pthread_self(), "modbus-server");
  auto& l = *loop_;
  std::array<epoll_event, 64> events{};
  std::array<std::uint8_t, modbus::max_adu_bytes> reply{};
  const auto policy_rw = map_.policy(!config_.read_only);
  const auto policy_ro = map_.policy(false);

  auto accept_all = [&] {
    for (;;) {
      sockaddr_in peer{};
      socklen_t len = sizeof peer;
      const int fd = accept4(l.listen_fd, reinterpret_cast<sockaddr*>(&peer), &len,
                             SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (fd < 0) return;
      const TimeNs now = mono_ns();
      if (l.conns.size() >= config_.max_connections && !l.conns.empty()) {
        // Connections that never sent a request go first (a flood of silent connects must not
        // push out a PLC that polls slowly), then the one idle longest.
        auto oldest = std::min_element(l.conns.begin(), l.conns.end(), [](const auto& a, const auto& b) {
          const bool a_silent = a.second.answered == 0, b_silent = b.second.answered == 0;
          if (a_silent != b_silent) return a_silent;
          return a.second.last_activity < b.second.last_activity;
        });
        {
          std::lock_guard lock(map_mutex_);  // counted before the close, as in expire()
          ++l.stats.closed_full;
        }
        close_conn(l.conns, l.epoll_fd, oldest->first);
      }
      set_keepalive(fd, config_);
      Connection& c = l.conns[fd];
      c.fd = fd;
      c.last_activity = now;
      c.writes_allowed = !config_.read_only &&
                         (l.allow_list.empty() || std::find(l.allow_list.begin(), l.allow_list.end(),
                                                            peer.sin_addr.s_addr) != l.allow_list.end());
      epoll_event ev{};
      ev.events = EPOLLIN | EPOLLRDHUP;
      ev.data.fd = fd;
      epoll_ctl(l.epoll_fd, EPOLL_CTL_ADD, fd, &ev);
      std::lock_guard lock(map_mutex_);
      ++l.stats.accepted;
    }
  };

  // Frames and answers what is buffered; false when the connection must be closed.
  auto serve = [&](Connection& c, TimeNs now) {
    std::size_t offset = 0;
    bool keep = true;
    while (keep) {
      const auto buf = std::span<const std::uint8_t>(c.rx.data() + offset, c.rx_size - offset);
      const auto res = modbus::check_frame(buf, c.writes_allowed ? policy_rw : policy_ro);
      if (res.status == modbus::FrameStatus::incomplete) break;
      offset += res.consumed;
      std::lock_guard lock(map_mutex_);
      switch (res.status) {
        case modbus::FrameStatus::request: {
          const std::size_t n = map_.execute(res.request, clock_.now(), reply);
          c.tx.insert(c.tx.end(), reply.begin(), reply.begin() + static_cast<std::ptrdiff_t>(n));
          ++c.answered;
          ++l.stats.requests;
          break;
        }
        case modbus::FrameStatus::exception:
          c.tx.insert(c.tx.end(), res.reply.begin(), res.reply.end());
          ++c.answered;
          ++l.stats.exceptions;
          break;
        case modbus::FrameStatus::discard: ++l.stats.discarded; break;
        case modbus::FrameStatus::close:
          ++l.stats.closed_framing;
          keep = false;
          break;
        case modbus::FrameStatus::incomplete: break;
      }
    }
    std::memmove(c.rx.data(), c.rx.data() + offset, c.rx_size - offset);
    c.rx_size -= offset;
    if (c.rx_size == 0) c.request_started = -1;
    else if (offset > 0 || c.request_started < 0) c.request_started = now;
    const bool flushed = flush(c, l.epoll_fd);  // answers before a framing error still go out
    return keep && flushed;
  };

  auto on_readable = [&](Connection& c) {
    const TimeNs now = mono_ns();
    const ssize_t n = recv(c.fd, c.rx.data() + c.rx_size, rx_capacity - c.rx_size, MSG_DONTWAIT);
    if (n == 0) return false;
    if (n < 0) return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR;
    c.rx_size += static_cast<std::size_t>(n);
    c.last_activity = now;
    if (c.request_started < 0) c.request_started = now;
    return serve(c, now);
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
    wait_ms = expire(mono_ns());
    std::lock_guard lock(map_mutex_);
    l.stats.open = l.conns.size();
  }
}

}  // namespace plc_io
