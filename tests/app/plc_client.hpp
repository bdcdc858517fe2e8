#pragma once
// The PLC in the app tests: libmodbus's client on loopback, reading the whole cell-to-PLC block in
// one request (one consistent snapshot) and writing control bits as a PLC does.
#include <doctest/doctest.h>
#include <modbus/modbus.h>

#include <array>
#include <cerrno>
#include <cstdint>

#include "plc_io/plc_map.hpp"
#include "plc_io/register_words.hpp"

namespace test_plc {

using Registers = std::array<std::uint16_t, plc_io::reg::input_count>;

inline std::uint32_t u32_at(const Registers& r, std::uint16_t at) {
  return static_cast<std::uint32_t>(r[at]) << 16 | r[at + 1u];  // high word first (the default)
}

// Fault code n: whether it is active (fault_bits) and how often it occurred (count_fault_n).
inline bool fault_active(const Registers& r, plc_io::FaultCode code) {
  return (r[plc_io::reg::fault_bits] >> (static_cast<unsigned>(code) - 1u) & 1u) != 0;
}
inline std::uint32_t fault_count(const Registers& r, plc_io::FaultCode code) {
  return u32_at(r, static_cast<std::uint16_t>(plc_io::reg::count_faults + 2 * (static_cast<unsigned>(code) - 1u)));
}

struct Plc {
  modbus_t* ctx = nullptr;
  explicit Plc(int port) {
    ctx = modbus_new_tcp("127.0.0.1", port);
    modbus_set_slave(ctx, 1);
    modbus_set_response_timeout(ctx, 1, 0);
  }
  ~Plc() {
    modbus_close(ctx);
    modbus_free(ctx);
  }
  Plc(const Plc&) = delete;
  Plc& operator=(const Plc&) = delete;
  bool connect() { return modbus_connect(ctx) == 0; }
  float f32_at(const Registers& r, std::uint16_t at) const {
    return plc_io::get_f32(std::span<const std::uint16_t, 2>(&r[at], 2), plc_io::WordOrder::high_first);
  }
  Registers read() {
    Registers r{};
    REQUIRE(modbus_read_input_registers(ctx, 0, plc_io::reg::input_count, r.data()) == plc_io::reg::input_count);
    return r;
  }
  void control(std::uint16_t bits) { REQUIRE(modbus_write_register(ctx, plc_io::reg::control, bits) == 1); }
  void write(std::uint16_t address, std::uint16_t value) { REQUIRE(modbus_write_register(ctx, address, value) == 1); }
  // The belt speed as the map takes it: one function 16 of both registers, high word first.
  // Returns the exception code the cell answered with, or 0 when it took the value.
  int write_belt_speed(float v) {
    std::array<std::uint16_t, 2> w{};
    plc_io::put_f32(w, v, plc_io::WordOrder::high_first);
    if (modbus_write_registers(ctx, plc_io::reg::plc_belt_speed_mm_s, 2, w.data()) == 2) return 0;
    return errno - MODBUS_ENOBASE;
  }
};

}  // namespace test_plc
