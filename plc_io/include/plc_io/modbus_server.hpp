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

struct sockaddr_in;

namespace plc_io {

// Who may write (functions 06 and 16; a refused write gets exception 01).
enum class WritePolicy {
  allow_list,  // the addresses in write_allow_list; with the list empty, every client of a
               // loopback bind (this machine only). A bind to any other address needs the list.
  any,         // every client that reaches the port: must be said explicitly
  none,        // read-only
};

struct ModbusServerConfig {
  std::string bind_address = "127.0.0.1";  // a real line: the PLC network's interface address
  std::uint16_t port = 1502;               // a real line: 502 (needs CAP_NET_BIND_SERVICE); 0: any free
  WritePolicy writes = WritePolicy::allow_list;
  std::vector<std::string> write_allow_list;  // IPv4 addresses that may write (writes: allow_list)
  // Connections. When a limit is reached a connection of the newcomer's own kind makes room: the
  // same address's at its cap, else one not on the allow-list; one that never sent a request
  // first, else the one idle longest, and a connection in use only once idle for
  // min_idle_to_replace_ns (else the newcomer is refused). Allow-listed addresses are never
  // pushed out by others, and an allow-listed newcomer always gets in while others hold slots.
  std::size_t max_connections = 16;
  std::size_t max_connections_per_address = 8;
  std::size_t reserved_for_allow_list = 4;  // slots only allow-listed addresses may take
  TimeNs min_idle_to_replace_ns = ns_from_s(1);
  TimeNs request_timeout_ns = ns_from_ms(200);  // a started request must be complete by then
  TimeNs idle_timeout_ns = 0;              // 0: idle connections stay open (keepalive finds dead ones)
  TimeNs accept_backoff_ns = ns_from_ms(100);  // accept paused this long when out of descriptors
  int keepalive_idle_s = 10, keepalive_interval_s = 2, keepalive_count = 3;
  int thread_priority = 0;  // SCHED_FIFO priority of the loop thread (below the actuation's); 0: normal
  PlcMapConfig map;
};

// Start-up check: "" or "key: expected ..., got ..." for the first bad field.
std::string validate(const ModbusServerConfig& c);
bool is_loopback(const std::string& ipv4);

struct ModbusServerStats {
  std::uint64_t accepted = 0, open = 0, closed_full = 0, closed_timeout = 0, closed_framing = 0;
  std::uint64_t refused_full = 0;     // newcomers closed at once: no connection of their kind to replace
  std::uint64_t accept_failures = 0;  // accept() failed for lack of descriptors or memory
  std::uint64_t requests = 0, exceptions = 0, discarded = 0;
};

class ModbusServer {
 public:
  // `clock` times the PLC watchdog (virtual in tests); socket deadlines use the monotonic clock.
  ModbusServer(ModbusServerConfig config, const Clock& clock);
  ModbusServer(const ModbusServer&) = delete;
  ModbusServer& operator=(const ModbusServer&) = delete;
  ~ModbusServer();

  IoStatus start();  // validate, bind, listen, start the loop thread
  void stop();
  std::uint16_t port() const { return bound_port_; }

  void publish(const CellSnapshot& snapshot, std::span<const InspectionResult> new_results = {});
  PlcCommands take_commands();
  void report_recipe_change(bool ok);
  ModbusServerStats stats() const;

 private:
  struct Loop;
  class Handler;
  void run();
  void accept_all();
  void admit(int fd, const sockaddr_in& peer);

  ModbusServerConfig config_;
  const Clock& clock_;
  mutable std::mutex map_mutex_;
  PlcMap map_;
  std::unique_ptr<Loop> loop_;
  std::thread thread_;
  std::uint16_t bound_port_ = 0;
};

}  // namespace plc_io
