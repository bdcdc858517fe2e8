#pragma once
// Building Modbus TCP frames byte by byte in tests (independent of the code under test).
#include <cstdint>
#include <initializer_list>
#include <vector>

namespace test_modbus {

inline std::vector<std::uint8_t> adu(std::uint16_t tid, std::uint16_t protocol, std::uint16_t length,
                                     std::uint8_t unit, std::initializer_list<std::uint8_t> pdu) {
  std::vector<std::uint8_t> b = {static_cast<std::uint8_t>(tid >> 8), static_cast<std::uint8_t>(tid),
                                 static_cast<std::uint8_t>(protocol >> 8), static_cast<std::uint8_t>(protocol),
                                 static_cast<std::uint8_t>(length >> 8), static_cast<std::uint8_t>(length), unit};
  b.reserve(b.size() + pdu.size());
  for (std::uint8_t x : pdu) b.push_back(x);  // (insert() trips a GCC 12 -Warray-bounds false positive)
  return b;
}

// A well-formed request: the MBAP length is computed.
inline std::vector<std::uint8_t> req(std::uint16_t tid, std::uint8_t unit, std::initializer_list<std::uint8_t> pdu) {
  return adu(tid, 0, static_cast<std::uint16_t>(pdu.size() + 1), unit, pdu);
}

inline std::vector<std::uint8_t> exc(std::uint16_t tid, std::uint8_t unit, std::uint8_t fc, std::uint8_t code) {
  return adu(tid, 0, 3, unit, {static_cast<std::uint8_t>(fc | 0x80), code});
}

inline std::uint8_t hi(unsigned v) { return static_cast<std::uint8_t>(v >> 8); }
inline std::uint8_t lo(unsigned v) { return static_cast<std::uint8_t>(v & 0xFF); }

}  // namespace test_modbus
