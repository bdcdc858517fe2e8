#include "plc_io/modbus_link.hpp"

#include <modbus/modbus.h>

#include <cerrno>

namespace plc_io {

std::string validate(const ModbusLinkConfig& c) {
  if (c.host.empty()) return "host: expected an IPv4 address or host name";
  if (c.port == 0) return "port: expected 1..65535";
  if (c.response_timeout_ns <= 0 || c.response_timeout_ns > ns_from_s(10))
    return "response_timeout_ms: expected 1..10000";
  if (c.reconnect_interval_ns < 0) return "reconnect_interval_ms: expected >= 0";
  return "";
}

ModbusLink::ModbusLink(ModbusLinkConfig config, const Clock& clock) : config_(std::move(config)), clock_(clock) {}

ModbusLink::~ModbusLink() { disconnect(); }

std::string ModbusLink::endpoint() const { return config_.host + ":" + std::to_string(config_.port); }

IoStatus ModbusLink::connect() {
  if (ctx_) return IoStatus::success();
  const TimeNs now = clock_.now();
  if (last_attempt_ >= 0 && now - last_attempt_ < config_.reconnect_interval_ns)
    return IoStatus::fail(IoCode::unavailable, endpoint() + ": not connected (next attempt pending)");
  last_attempt_ = now;
  ctx_ = modbus_new_tcp(config_.host.c_str(), config_.port);
  if (!ctx_) return IoStatus::fail(IoCode::config, endpoint() + ": " + modbus_strerror(errno));
  const auto us = config_.response_timeout_ns / 1000;
  modbus_set_response_timeout(ctx_, static_cast<std::uint32_t>(us / 1'000'000), static_cast<std::uint32_t>(us % 1'000'000));
  modbus_set_slave(ctx_, config_.unit_id);
  if (modbus_connect(ctx_) != 0) return failed("connect");
  return IoStatus::success();
}

void ModbusLink::disconnect() {
  if (!ctx_) return;
  modbus_close(ctx_);
  modbus_free(ctx_);
  ctx_ = nullptr;
}

IoStatus ModbusLink::failed(const char* what) {
  const int err = errno;
  disconnect();  // the next call reconnects
  const IoCode code = err == ETIMEDOUT ? IoCode::timeout : IoCode::unavailable;
  return IoStatus::fail(code, endpoint() + ": " + what + ": " + modbus_strerror(err));
}

IoStatus ModbusLink::write_coil(std::uint16_t address, bool value) {
  if (auto st = connect(); !st.ok()) return st;
  if (modbus_write_bit(ctx_, address, value ? 1 : 0) != 1) return failed("write coil");
  return IoStatus::success();
}

IoStatus ModbusLink::read_holding(std::uint16_t address, std::span<std::uint16_t> out) {
  if (auto st = connect(); !st.ok()) return st;
  const int n = static_cast<int>(out.size());
  if (modbus_read_registers(ctx_, address, n, out.data()) != n) return failed("read holding registers");
  return IoStatus::success();
}

IoStatus ModbusLink::read_input(std::uint16_t address, std::span<std::uint16_t> out) {
  if (auto st = connect(); !st.ok()) return st;
  const int n = static_cast<int>(out.size());
  if (modbus_read_input_registers(ctx_, address, n, out.data()) != n) return failed("read input registers");
  return IoStatus::success();
}

IoStatus ModbusLink::read_discrete_input(std::uint16_t address, bool& value) {
  if (auto st = connect(); !st.ok()) return st;
  std::uint8_t bit = 0;
  if (modbus_read_input_bits(ctx_, address, 1, &bit) != 1) return failed("read discrete input");
  value = bit != 0;
  return IoStatus::success();
}

}  // namespace plc_io
