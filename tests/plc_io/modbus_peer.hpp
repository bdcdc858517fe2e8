#pragma once
// A remote-I/O peer for tests: a libmodbus TCP server on loopback (an implementation we did not
// write) with 16 coils and 16 holding registers. It records every coil write with the test's
// clock, so reject pulses can be checked against their schedule.
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <mutex>
#include <stdexcept>
#include <thread>
#include <vector>

#include "plc_io/clock.hpp"

namespace test_modbus {

struct CoilWrite {
  std::uint16_t coil;
  bool on;
  plc_io::TimeNs at;
};

class ModbusPeer {
 public:
  ModbusPeer(const plc_io::Clock& clock, std::uint16_t port = 0) : clock_(clock) {
    ctx_ = modbus_new_tcp("127.0.0.1", port);
    map_ = modbus_mapping_new(16, 0, 16, 0);
    listen_fd_ = modbus_tcp_listen(ctx_, 1);
    if (listen_fd_ < 0) throw std::runtime_error("peer listen");
    sockaddr_in sa{};
    socklen_t len = sizeof sa;
    getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&sa), &len);
    port_ = ntohs(sa.sin_port);
    thread_ = std::thread([this] { run(); });
  }
  ~ModbusPeer() {
    stopping_ = true;
    shutdown(listen_fd_, SHUT_RDWR);
    const int c = client_fd_.load();
    if (c >= 0) shutdown(c, SHUT_RDWR);
    thread_.join();
    ::close(listen_fd_);
    modbus_mapping_free(map_);
    modbus_free(ctx_);
  }
  std::uint16_t port() const { return port_; }
  std::vector<CoilWrite> writes() const {
    std::lock_guard lock(mutex_);
    return writes_;
  }
  void set_holding(std::uint16_t address, std::uint16_t value) {
    std::lock_guard lock(mutex_);
    map_->tab_registers[address] = value;
  }

 private:
  void run() {
    std::vector<std::uint8_t> query(MODBUS_TCP_MAX_ADU_LENGTH);
    while (!stopping_) {
      int fd = listen_fd_;
      const int client = modbus_tcp_accept(ctx_, &fd);
      if (client < 0) return;
      client_fd_ = client;
      for (;;) {
        const int n = modbus_receive(ctx_, query.data());
        if (n < 0) break;
        if (n == 0) continue;
        std::lock_guard lock(mutex_);
        if (query[7] == 0x05)
          writes_.push_back({static_cast<std::uint16_t>(query[8] << 8 | query[9]), query[10] == 0xFF, clock_.now()});
        modbus_reply(ctx_, query.data(), n, map_);
      }
      client_fd_ = -1;
      modbus_close(ctx_);
    }
  }

  const plc_io::Clock& clock_;
  modbus_t* ctx_ = nullptr;
  modbus_mapping_t* map_ = nullptr;
  int listen_fd_ = -1;
  std::atomic<int> client_fd_{-1};
  std::uint16_t port_ = 0;
  std::atomic<bool> stopping_{false};
  mutable std::mutex mutex_;
  std::vector<CoilWrite> writes_;
  std::thread thread_;
};

}  // namespace test_modbus
