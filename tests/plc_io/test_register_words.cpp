#include <doctest/doctest.h>

#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>

#include "plc_io/register_words.hpp"

using plc_io::WordOrder;

TEST_CASE("u32 goes high word first by default and low word first when swapped") {
  std::array<std::uint16_t, 2> r{};
  plc_io::put_u32(r, 0x12345678u, WordOrder::high_first);
  CHECK(r[0] == 0x1234);
  CHECK(r[1] == 0x5678);
  plc_io::put_u32(r, 0x12345678u, WordOrder::low_first);
  CHECK(r[0] == 0x5678);
  CHECK(r[1] == 0x1234);
}

TEST_CASE("f32 1234.5 is the IEEE pattern 0x449A5000") {
  std::array<std::uint16_t, 2> r{};
  plc_io::put_f32(r, 1234.5f, WordOrder::high_first);
  CHECK(r[0] == 0x449A);
  CHECK(r[1] == 0x5000);
}

TEST_CASE("u32, i32 and f32 round-trip bit-exactly in both word orders over random values") {
  std::mt19937 rng(7);
  for (int i = 0; i < 100000; ++i) {
    const auto bits = static_cast<std::uint32_t>(rng());
    for (auto order : {WordOrder::high_first, WordOrder::low_first}) {
      std::array<std::uint16_t, 2> r{};
      plc_io::put_u32(r, bits, order);
      REQUIRE(plc_io::get_u32(r, order) == bits);
      plc_io::put_i32(r, std::bit_cast<std::int32_t>(bits), order);
      REQUIRE(plc_io::get_i32(r, order) == std::bit_cast<std::int32_t>(bits));
      plc_io::put_f32(r, std::bit_cast<float>(bits), order);
      REQUIRE(std::bit_cast<std::uint32_t>(plc_io::get_f32(r, order)) == bits);  // NaNs too
    }
  }
}

TEST_CASE("f32 edge values round-trip: zero signs, infinities, denormals, extremes") {
  const float values[] = {0.0f, -0.0f, std::numeric_limits<float>::infinity(),
                          -std::numeric_limits<float>::infinity(), std::numeric_limits<float>::denorm_min(),
                          std::numeric_limits<float>::max(), std::numeric_limits<float>::lowest(), 1e-30f};
  for (float v : values) {
    std::array<std::uint16_t, 2> r{};
    plc_io::put_f32(r, v, WordOrder::low_first);
    CHECK(std::bit_cast<std::uint32_t>(plc_io::get_f32(r, WordOrder::low_first)) ==
          std::bit_cast<std::uint32_t>(v));
  }
}
