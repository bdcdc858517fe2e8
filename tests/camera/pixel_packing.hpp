#pragma once
// Test-side packers written from the pixel formats' definitions (GigE Vision 2.0 packed formats,
// PFNC "p" bit streams, little-endian 16-bit words): the reference the conversions are checked
// against, shared by the pure test and the one over GigE Vision.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "cell/camera/pixel_format.hpp"

namespace cell::camera::testing {

// The bit stream PFNC "p" formats use: pixel i occupies bits [i*bits, (i+1)*bits) of the row,
// least significant bit first within each byte.
inline void pack_lsb_first(const std::vector<unsigned>& values, int bits, std::uint8_t* row) {
  for (std::size_t i = 0; i < values.size(); ++i)
    for (int b = 0; b < bits; ++b) {
      const std::size_t bit = i * static_cast<std::size_t>(bits) + static_cast<std::size_t>(b);
      if ((values[i] >> b) & 1u) row[bit / 8] = static_cast<std::uint8_t>(row[bit / 8] | (1u << (bit % 8)));
    }
}

// GigE Vision 2.0 "Mono10Packed"/"Mono12Packed": pixel pair (p0, p1) in 3 bytes,
// B0 = p0's high 8 bits, B2 = p1's high 8 bits, B1 = p0's low bits in bits 0.., p1's in bits 4..
inline void pack_gige(const std::vector<unsigned>& values, int bits, std::uint8_t* row) {
  const int low = bits - 8;
  for (std::size_t i = 0; i < values.size(); ++i) {
    std::uint8_t* pair = row + (i / 2) * 3;
    if (i % 2 == 0) {
      pair[0] = static_cast<std::uint8_t>(values[i] >> low);
      pair[1] = static_cast<std::uint8_t>(pair[1] | (values[i] & ((1u << low) - 1u)));
    } else {
      pair[2] = static_cast<std::uint8_t>(values[i] >> low);
      pair[1] = static_cast<std::uint8_t>(pair[1] | ((values[i] & ((1u << low) - 1u)) << 4));
    }
  }
}

inline void pack_row(const PixelFormat& f, const std::vector<unsigned>& values, std::uint8_t* row) {
  switch (f.packing) {
    case PixelPacking::mono8:
      for (std::size_t i = 0; i < values.size(); ++i) row[i] = static_cast<std::uint8_t>(values[i]);
      break;
    case PixelPacking::unpacked16:
      for (std::size_t i = 0; i < values.size(); ++i) {
        row[2 * i] = static_cast<std::uint8_t>(values[i] & 0xFF);
        row[2 * i + 1] = static_cast<std::uint8_t>(values[i] >> 8);
      }
      break;
    case PixelPacking::gige_packed: pack_gige(values, f.bits, row); break;
    case PixelPacking::pfnc_lsb_packed: pack_lsb_first(values, f.bits, row); break;
  }
}


}  // namespace cell::camera::testing
