#include "plc_io/register_words.hpp"

#include <bit>

namespace plc_io {

void put_u32(std::span<std::uint16_t, 2> regs, std::uint32_t value, WordOrder order) {
  const auto high = static_cast<std::uint16_t>(value >> 16);
  const auto low = static_cast<std::uint16_t>(value & 0xFFFFu);
  regs[0] = order == WordOrder::high_first ? high : low;
  regs[1] = order == WordOrder::high_first ? low : high;
}

std::uint32_t get_u32(std::span<const std::uint16_t, 2> regs, WordOrder order) {
  const std::uint32_t high = order == WordOrder::high_first ? regs[0] : regs[1];
  const std::uint32_t low = order == WordOrder::high_first ? regs[1] : regs[0];
  return (high << 16) | low;
}

void put_i32(std::span<std::uint16_t, 2> regs, std::int32_t value, WordOrder order) {
  put_u32(regs, std::bit_cast<std::uint32_t>(value), order);
}

std::int32_t get_i32(std::span<const std::uint16_t, 2> regs, WordOrder order) {
  return std::bit_cast<std::int32_t>(get_u32(regs, order));
}

void put_f32(std::span<std::uint16_t, 2> regs, float value, WordOrder order) {
  put_u32(regs, std::bit_cast<std::uint32_t>(value), order);
}

float get_f32(std::span<const std::uint16_t, 2> regs, WordOrder order) {
  return std::bit_cast<float>(get_u32(regs, order));
}

}  // namespace plc_io
