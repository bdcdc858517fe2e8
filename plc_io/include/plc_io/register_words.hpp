#pragma once
// 32-bit values in 16-bit Modbus registers. The Modbus spec (Application Protocol V1.1b3, 4.2)
// defines only 16-bit big-endian registers; a 32-bit value takes two, in an order the vendors
// disagree on. We default to high word first ("ABCD") and offer the swap ("CDAB").
// Our own code, because libmodbus 3.1.6's float helpers do not round-trip.
#include <cstdint>
#include <span>

namespace plc_io {

enum class WordOrder { high_first, low_first };

void put_u32(std::span<std::uint16_t, 2> regs, std::uint32_t value, WordOrder order);
std::uint32_t get_u32(std::span<const std::uint16_t, 2> regs, WordOrder order);
void put_i32(std::span<std::uint16_t, 2> regs, std::int32_t value, WordOrder order);
std::int32_t get_i32(std::span<const std::uint16_t, 2> regs, WordOrder order);
// IEEE-754 binary32, bit-exact (NaN payloads included).
void put_f32(std::span<std::uint16_t, 2> regs, float value, WordOrder order);
float get_f32(std::span<const std::uint16_t, 2> regs, WordOrder order);

}  // namespace plc_io
