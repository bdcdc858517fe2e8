#pragma once
// The PLC's Modbus TCP server: an epoll loop on its own thread with non-blocking sockets. Every
// request is framed and checked by modbus::check_frame (with a deadline per request) and answered
// from the PlcMap; replies are built by our own code from the checked request, so no libmodbus
// code sees what a client sends. The cell calls publish() and take_commands(); neither waits on a
// client (they take one mutex that the loop holds only while executing one checked request).
#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "plc_io/clock.hpp"
#include "plc_io/io_status.hpp"
#include "plc_io/plc_map.hpp"

namespace plc_io {

struct ModbusServerConfig {
  std::string bind_address = "127.0.0.1";  // a real line: the PLC network's interface address
  std::uint16_t port = 1502;               // a real line: 502 (needs CAP_NET_BIND_SERVICE); 0: any free
  std::size_t max_connections = 16;        // when full, the connection idle longest is closed
  TimeNs request_timeout_ns = ns_from_ms(200);  // a started request must be complete by then
  TimeNs idle_timeout_ns = 0;              // 0: idle connections stay open (keepalive finds dead ones)
  bool read_only = false;                  // refuse every write with exception 01
  std::vector<std::string> write_allow_list;  // IPv4 addresses that may write; empty: all may
  int keepalive_idle_s = 10, keepalive_interval_s = 2, keepalive_count = 3;
  PlcMapConfig map;
};

struct ModbusServerStats {
  std::uint64_t accepted = 0, open = 0, closed_full = 0, closed_timeout = 0, closed_framing = 0;
  std::uint64_t requests = 0, exceptions = 0, discarded = 0;
};

class ModbusServer {
 public:
  // `clock` times the PLC watchdog (virtual in tests); socket deadlines use the monotonic clock.
  ModbusServer(ModbusServerConfig config, const Clock& clock);
  ModbusServer(const ModbusServer&) = delete;
  ModbusServer& operator=(const ModbusServer&) = delete;
  ~ModbusServer();

  IoStatus start();  // bind, listen, start the loop thread
  void stop();
  std::uint16_t port() const { return bound_port_; }

  void publish(const CellSnapshot& snapshot, std::span<const InspectionResult> new_results = {});
  PlcCommands take_commands();
  void report_recipe_change(bool ok);
  ModbusServerStats stats() const;

 private:
  struct Loop;
  void run();

  ModbusServerConfig config_;
  const Clock& clock_;
  mutable std::mutex map_mutex_;
  PlcMap map_;
  std::unique_ptr<Loop> loop_;
  std::thread thread_;
  std::uint16_t bound_port_ = 0;
};

}  // namespace plc_io
