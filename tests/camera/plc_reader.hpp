#pragma once
// The PLC's side of the cell's register map in the camera tests: libmodbus's client on loopback,
// reading the whole cell-to-PLC block in one request (one snapshot).
#include <modbus/modbus.h>

#include <array>
#include <cstdint>
#include <optional>

#include "plc_io/plc_map.hpp"

namespace camera_tests {

namespace reg = plc_io::reg;
using Snapshot = std::array<std::uint16_t, reg::input_count>;

class PlcReader {
 public:
  explicit PlcReader(int port) : ctx_(modbus_new_tcp("127.0.0.1", port)) {
    modbus_set_slave(ctx_, 1);
    modbus_set_response_timeout(ctx_, 1, 0);
  }
  ~PlcReader() {
    modbus_close(ctx_);
    modbus_free(ctx_);
  }
  PlcReader(const PlcReader&) = delete;
  PlcReader& operator=(const PlcReader&) = delete;

  // One snapshot; none while the server is not up yet (or the link broke: it reconnects).
  std::optional<Snapshot> read() {
    if (!connected_) connected_ = modbus_connect(ctx_) == 0;
    if (!connected_) return std::nullopt;
    Snapshot r{};
    if (modbus_read_input_registers(ctx_, 0, reg::input_count, r.data()) != reg::input_count) {
      modbus_close(ctx_);
      connected_ = false;
      return std::nullopt;
    }
    return r;
  }

 private:
  modbus_t* ctx_;
  bool connected_ = false;
};

inline std::uint32_t u32_at(const Snapshot& r, std::uint16_t at) {
  return static_cast<std::uint32_t>(r[at]) << 16 | r[at + 1u];  // high word first (the default)
}
inline bool has_status(const Snapshot& r, plc_io::StatusBit b) { return (r[reg::status] & plc_io::bit(b)) != 0; }
inline bool fault_active(const Snapshot& r, plc_io::FaultCode code) {
  return (r[reg::fault_bits] & (1u << (static_cast<unsigned>(code) - 1))) != 0;
}
inline std::uint32_t fault_count(const Snapshot& r, plc_io::FaultCode code) {
  return u32_at(r, static_cast<std::uint16_t>(reg::count_faults + 2 * (static_cast<unsigned>(code) - 1)));
}

}  // namespace camera_tests
