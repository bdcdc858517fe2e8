#pragma once
// A minimal blocking loopback TCP client for tests, with bounded waits (poll) everywhere.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <vector>

namespace test_modbus {

class TcpClient {
 public:
  // `source`: the loopback address to connect from (127.0.0.0/8 are all this machine's).
  // `connect`: false makes the socket only; connect_now() connects it later.
  explicit TcpClient(std::uint16_t port, const char* source = nullptr, bool connect = true) : port_(port) {
    fd_ = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd_ < 0) throw std::runtime_error("socket");
    if (source != nullptr) {
      sockaddr_in from{};
      from.sin_family = AF_INET;
      inet_pton(AF_INET, source, &from.sin_addr);
      if (bind(fd_, reinterpret_cast<sockaddr*>(&from), sizeof from) != 0) throw std::runtime_error("bind");
    }
    if (connect) connect_now();
  }
  void connect_now() {
    sockaddr_in sa{};
    sa.sin_family = AF_INET;
    sa.sin_port = htons(port_);
    sa.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::connect(fd_, reinterpret_cast<sockaddr*>(&sa), sizeof sa) != 0) throw std::runtime_error("connect");
    const int on = 1;
    setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &on, sizeof on);
  }
  TcpClient(const TcpClient&) = delete;
  TcpClient& operator=(const TcpClient&) = delete;
  ~TcpClient() { if (fd_ >= 0) ::close(fd_); }

  void send_bytes(std::span<const std::uint8_t> b) {
    std::size_t off = 0;
    while (off < b.size()) {
      const ssize_t n = ::send(fd_, b.data() + off, b.size() - off, MSG_NOSIGNAL);
      if (n <= 0) return;  // the server closed on us; the caller checks what it reads
      off += static_cast<std::size_t>(n);
    }
  }

  // Reads exactly n bytes, or fewer if the peer closes or timeout_ms passes.
  std::vector<std::uint8_t> recv_bytes(std::size_t n, int timeout_ms) {
    std::vector<std::uint8_t> out;
    const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    while (out.size() < n) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(end - std::chrono::steady_clock::now()).count();
      if (left <= 0) break;
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, static_cast<int>(left)) <= 0) break;
      std::uint8_t buf[512];
      const ssize_t got = ::recv(fd_, buf, std::min(sizeof buf, n - out.size()), 0);
      if (got <= 0) {
        closed_ = true;
        break;
      }
      out.insert(out.end(), buf, buf + got);
    }
    return out;
  }

  // A Modbus TCP reply: the 6-byte MBAP prefix, then its length.
  std::vector<std::uint8_t> recv_adu(int timeout_ms) {
    auto head = recv_bytes(6, timeout_ms);
    if (head.size() < 6) return head;
    const std::size_t len = static_cast<std::size_t>(head[4] << 8 | head[5]);
    auto body = recv_bytes(len, timeout_ms);
    head.insert(head.end(), body.begin(), body.end());
    return head;
  }

  // True if the server closes the connection within timeout_ms (no data expected).
  bool closed_within(int timeout_ms) {
    if (closed_) return true;
    recv_bytes(1, timeout_ms);
    return closed_;
  }

  int fd() const { return fd_; }

 private:
  std::uint16_t port_ = 0;
  int fd_ = -1;
  bool closed_ = false;
};

inline double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace test_modbus
