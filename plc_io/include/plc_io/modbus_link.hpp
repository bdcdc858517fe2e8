#pragma once
// A libmodbus TCP client connection to a remote I/O device, with bounded response time and
// reconnect (at most once per reconnect interval, so a dead peer does not stall the caller).
// Used by the Modbus coil reject output and the Modbus counter encoder.
#include <cstdint>
#include <span>
#include <string>

#include "plc_io/clock.hpp"
#include "plc_io/io_status.hpp"

struct _modbus;  // libmodbus's context (modbus_t)

namespace plc_io {

struct ModbusLinkConfig {
  std::string host = "127.0.0.1";
  std::uint16_t port = 502;
  std::uint8_t unit_id = 1;
  TimeNs response_timeout_ns = ns_from_ms(20);
  TimeNs reconnect_interval_ns = ns_from_ms(500);
};

// Start-up check: returns "" or "key: expected ..." for the first bad field.
std::string validate(const ModbusLinkConfig& c);

class ModbusLink {
 public:
  ModbusLink(ModbusLinkConfig config, const Clock& clock);
  ModbusLink(const ModbusLink&) = delete;
  ModbusLink& operator=(const ModbusLink&) = delete;
  ~ModbusLink();

  IoStatus connect();  // reconnects if needed, rate-limited
  void disconnect();
  void allow_immediate_reconnect() { last_attempt_ = -1; }
  bool connected() const { return ctx_ != nullptr; }
  IoStatus write_coil(std::uint16_t address, bool value);
  IoStatus read_holding(std::uint16_t address, std::span<std::uint16_t> out);
  IoStatus read_input(std::uint16_t address, std::span<std::uint16_t> out);
  IoStatus read_discrete_input(std::uint16_t address, bool& value);
  std::string endpoint() const;

 private:
  IoStatus failed(const char* what);

  ModbusLinkConfig config_;
  const Clock& clock_;
  _modbus* ctx_ = nullptr;
  TimeNs last_attempt_ = -1;
};

}  // namespace plc_io
