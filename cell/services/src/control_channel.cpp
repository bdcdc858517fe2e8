#include "cell/services/control_channel.hpp"

#include <fcntl.h>
#include <poll.h>
#include <sched.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>

#include "plc_io/log.hpp"

namespace cell::services {

using namespace line;  // the line's types, as the services speak of them
namespace {

using plc_io::IoCode;
using plc_io::IoStatus;
using steady = std::chrono::steady_clock;

std::string errno_text(const std::string& what) { return what + ": " + std::strerror(errno); }

// A Unix socket's path lives in a fixed array (sun_path, 108 bytes on Linux, NUL included).
std::optional<sockaddr_un> socket_address(const std::string& path) {
  sockaddr_un a{};
  if (path.empty() || path.size() >= sizeof(a.sun_path)) return std::nullopt;
  a.sun_family = AF_UNIX;
  std::memcpy(a.sun_path, path.c_str(), path.size() + 1);
  return a;
}

int connect_to(const sockaddr_un& a) {
  const int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return -1;
  if (connect(fd, reinterpret_cast<const sockaddr*>(&a), sizeof(a)) != 0) {
    close(fd);
    return -1;
  }
  return fd;
}

int ms_left(steady::time_point deadline) {
  const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - steady::now()).count();
  return left > 0 ? static_cast<int>(left) : 0;
}

// Waits for `events` on fd until the deadline; false on timeout or error.
bool wait_for(int fd, short events, steady::time_point deadline) {
  for (;;) {
    pollfd p{fd, events, 0};
    const int n = poll(&p, 1, ms_left(deadline));
    if (n > 0) return true;
    if (n == 0 || errno != EINTR) return false;
  }
}

enum class LineRead { ok, too_long, timeout, closed };

// Reads up to and excluding the first newline, at most `limit` bytes in all, by the deadline.
LineRead read_line(int fd, std::size_t limit, steady::time_point deadline, std::string& line) {
  line.clear();
  char buf[128];
  for (;;) {
    if (!wait_for(fd, POLLIN, deadline)) return LineRead::timeout;
    const ssize_t n = recv(fd, buf, sizeof(buf), 0);
    if (n < 0 && (errno == EINTR || errno == EAGAIN)) continue;
    if (n <= 0) return line.empty() ? LineRead::closed : LineRead::ok;  // a last line without newline
    for (ssize_t i = 0; i < n; ++i) {
      if (buf[i] == '\n') return LineRead::ok;
      if (line.size() + 1 >= limit) return LineRead::too_long;
      line.push_back(buf[i]);
    }
  }
}

// Where a request holds a byte that is neither printable ASCII nor a tab, as "byte N is 0xHH", or
// "" when it holds none. Replies name the request, and raw control bytes (terminal escape
// sequences) must never travel back to the operator's terminal, nor into the log.
std::string unprintable_byte(const std::string& request) {
  const auto bad = std::find_if(request.begin(), request.end(), [](char ch) {
    const auto u = static_cast<unsigned char>(ch);
    return (u < 0x20 && u != '\t') || u > 0x7e;
  });
  if (bad == request.end()) return "";
  char hex[8];
  std::snprintf(hex, sizeof hex, "0x%02x", static_cast<unsigned>(static_cast<unsigned char>(*bad)));
  return "byte " + std::to_string(bad - request.begin() + 1) + " is " + hex;
}

bool write_all(int fd, const std::string& text, steady::time_point deadline) {
  std::size_t sent = 0;
  while (sent < text.size()) {
    if (!wait_for(fd, POLLOUT, deadline)) return false;
    const ssize_t n = send(fd, text.data() + sent, text.size() - sent, MSG_NOSIGNAL);
    if (n < 0 && (errno == EINTR || errno == EAGAIN)) continue;
    if (n <= 0) return false;
    sent += static_cast<std::size_t>(n);
  }
  return true;
}

// A socket file left by a cell that died is replaced; one a live cell answers on, or a path that
// is something else, is not ours to remove.
IoStatus clear_stale_socket(const std::string& path, const sockaddr_un& a) {
  struct stat st {};
  if (lstat(path.c_str(), &st) != 0) return errno == ENOENT ? IoStatus::success() : IoStatus::fail(IoCode::config, errno_text(path));
  if (!S_ISSOCK(st.st_mode)) return IoStatus::fail(IoCode::config, path + " exists and is not a socket");
  if (const int fd = connect_to(a); fd >= 0) {
    close(fd);
    return IoStatus::fail(IoCode::config, path + ": another cell is listening on it");
  }
  if (unlink(path.c_str()) != 0) return IoStatus::fail(IoCode::config, errno_text("removing stale " + path));
  return IoStatus::success();
}

// bind() of a Unix socket creates its file with mode 0777 & ~umask (Linux: unix_bind takes the
// socket inode's mode, masked by the umask; fchmod on the socket before bind cannot add bits the
// umask takes away, so under the usual umask 022 the group could not connect). A chmod by path
// after bind leaves a moment with the wrong mode and acts on whatever the path names by then. So
// the file is created with the umask that gives `mode` exactly, on a short-lived thread that has
// its own umask (unshare(CLONE_FS)): the process's umask, which the other threads use, never
// changes. Returns 0 or the errno of what failed.
int bind_with_mode(int fd, const sockaddr_un& a, mode_t mode) {
  int err = 0;
  bool own_umask = false;
  int unshare_err = 0;
  std::thread binder([&] {
    own_umask = unshare(CLONE_FS) == 0;
    if (!own_umask) {
      unshare_err = errno;
      return;
    }
    umask(~mode & 0777);
    if (bind(fd, reinterpret_cast<const sockaddr*>(&a), sizeof(a)) != 0) err = errno;
  });
  binder.join();
  if (own_umask) return err;
  // A sandbox that forbids unshare (a container's default seccomp profile): bound under the
  // process's umask, then given its mode by path before listen(), so no client can connect to it
  // in between (a socket that is not listening refuses every connection).
  plc_io::logger("control")->warn("control socket {}: unshare(CLONE_FS) refused ({}); its mode is set after bind, before listen",
                                  a.sun_path, std::strerror(unshare_err));
  if (bind(fd, reinterpret_cast<const sockaddr*>(&a), sizeof(a)) != 0) return errno;
  if (chmod(a.sun_path, mode) != 0) return errno;
  return 0;
}

}  // namespace

ControlServer::ControlServer(ControlConfig config, ControlHandler handler)
    : config_(std::move(config)), handler_(std::move(handler)) {}

ControlServer::~ControlServer() { stop(); }

IoStatus ControlServer::start() {
  const auto a = socket_address(config_.socket_path);
  if (!a) return IoStatus::fail(IoCode::config, "control socket path '" + config_.socket_path + "': expected 1.." +
                                                    std::to_string(sizeof(sockaddr_un::sun_path) - 1) + " bytes");
  if (auto st = clear_stale_socket(config_.socket_path, *a); !st.ok()) return st;
  listen_fd_ = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (listen_fd_ < 0) return IoStatus::fail(IoCode::unavailable, errno_text("socket"));
  const int bind_err = bind_with_mode(listen_fd_, *a, control_socket_mode);
  if (bind_err != 0) errno = bind_err;
  if (bind_err != 0 || listen(listen_fd_, 8) != 0) {
    const IoStatus st = IoStatus::fail(IoCode::unavailable, errno_text(config_.socket_path));
    close(listen_fd_);
    listen_fd_ = -1;
    return st;
  }
  stopping_ = false;
  thread_ = std::thread([this] { serve(); });
  return IoStatus::success();
}

void ControlServer::stop() {
  if (listen_fd_ < 0) return;
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  changed_.notify_all();
  if (thread_.joinable()) thread_.join();
  close(listen_fd_);
  listen_fd_ = -1;
  unlink(config_.socket_path.c_str());
}

void ControlServer::serve() {
  while (!stopping_) {
    pollfd p{listen_fd_, POLLIN, 0};
    if (poll(&p, 1, 100) <= 0) continue;  // wakes every 100 ms to see whether to stop
    const int fd = accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK);
    if (fd < 0) continue;
    serve_client(fd);
    close(fd);
  }
}

void ControlServer::serve_client(int fd) {
  std::string line;
  const LineRead got = read_line(fd, config_.max_request_bytes,
                                 steady::now() + std::chrono::milliseconds(config_.request_timeout_ms), line);
  std::string reply;
  if (got == LineRead::closed) return;
  if (!line.empty() && line.back() == '\r') line.pop_back();  // a CRLF line end (nc -C, telnet)
  if (got == LineRead::too_long) {
    reply = "error: request longer than " + std::to_string(config_.max_request_bytes) + " bytes";
  } else if (got == LineRead::timeout) {
    reply = "error: no complete request line within " + std::to_string(config_.request_timeout_ms) + " ms";
  } else if (const std::string bad = unprintable_byte(line); !bad.empty()) {
    reply = "error: request " + bad + ": expected printable ASCII text (switch NAME|NUMBER, or status)";
  } else {
    ControlDecision d = handler_(line);
    reply = d.work ? hand_to_cell(std::move(d.work)) : d.immediate;
  }
  write_all(fd, reply + "\n", steady::now() + std::chrono::milliseconds(config_.reply_timeout_ms));
}

// Posts the work for the processing thread and waits for its reply. Work not taken in time is
// withdrawn, so the cell never acts on a request its client was told was refused.
std::string ControlServer::hand_to_cell(ControlWork work) {
  std::unique_lock lock(mutex_);
  work_ = std::move(work);
  stage_ = Stage::waiting;
  const auto deadline = steady::now() + std::chrono::milliseconds(config_.answer_timeout_ms);
  changed_.wait_until(lock, deadline, [&] { return stage_ != Stage::waiting || stopping_; });
  if (stage_ == Stage::waiting) {
    stage_ = Stage::idle;
    work_ = nullptr;
    return stopping_ ? "refused: the cell stopped before taking the request"
                     : "refused: the cell did not take the request within " +
                           std::to_string(config_.answer_timeout_ms) + " ms (no frames?)";
  }
  // Taken: the processing thread finishes what it started (a swap between frames), so wait.
  changed_.wait(lock, [&] { return stage_ == Stage::done; });
  stage_ = Stage::idle;
  return std::move(reply_);
}

void ControlServer::service(CellLoop& loop) {
  ControlWork work;
  {
    std::unique_lock lock(mutex_, std::try_to_lock);
    if (!lock.owns_lock() || stage_ != Stage::waiting) return;
    work = std::move(work_);
    stage_ = Stage::running;
  }
  std::string reply = work(loop);
  {
    std::lock_guard lock(mutex_);
    reply_ = std::move(reply);
    stage_ = Stage::done;
  }
  changed_.notify_all();
}

std::optional<std::string> request_control(const std::string& socket_path, const std::string& request,
                                            int timeout_ms, std::string& why) {
  const auto a = socket_address(socket_path);
  if (!a) {
    why = "control socket path '" + socket_path + "' is empty or too long";
    return std::nullopt;
  }
  const int fd = connect_to(*a);
  if (fd < 0) {
    why = errno_text("cannot reach the cell at " + socket_path);
    return std::nullopt;
  }
  const auto deadline = steady::now() + std::chrono::milliseconds(timeout_ms);
  std::string reply;
  const bool sent = write_all(fd, request + "\n", deadline);
  const LineRead got = sent ? read_line(fd, 4096, deadline, reply) : LineRead::closed;
  close(fd);
  if (got == LineRead::ok) return reply;
  why = !sent ? "the cell closed the connection before the request was sent"
        : got == LineRead::timeout ? "no answer from the cell within " + std::to_string(timeout_ms) + " ms"
                                   : "the cell closed the connection without answering";
  return std::nullopt;
}

}  // namespace cell::services
