// Internal: the register-blocked quad screening loop, shared by the AVX2 and AVX-VNNI kernels
// (each translation unit compiles it for its own instruction set).
#pragma once

#include <immintrin.h>

#include "kernels.hpp"

namespace cell::vision::detail {

// Register-blocked: 4 output rows x 16 outputs = 8 int32 accumulators; one broadcast quad of
// taps feeds 8 multiply-adds of 4 pixels each. Dot4 adds the four products of one pixel quad
// to its int32 lane: maddubs (two unsaturated int16 pair sums, see kMaxScreenTap) widened by a
// madd with ones, or one AVX-VNNI dpbusd. |taps| <= 64 and pixels <= 255: a box of up to 100 000
// care pixels stays below 2^31.
template <class Dot4>
inline void screen_quads(const QuadTemplate& t, const std::uint32_t* qr, std::size_t stride, int y0, int nx,
                         std::int32_t* out, std::size_t ostride, Dot4 dot4) {
  const std::size_t nq = t.taps.size();
  int x = 0;
  for (; x + 8 < nx; x += 16) {
    __m256i a00 = _mm256_setzero_si256(), a01 = a00, a10 = a00, a11 = a00, a20 = a00, a21 = a00, a30 = a00, a31 = a00;
    for (std::size_t k = 0; k < nq; ++k) {
      const __m256i tap = _mm256_set1_epi32(t.taps[k]);
      const std::uint32_t* r0 = qr + static_cast<std::size_t>(y0 + t.dy[k]) * stride + t.dx[k] + x;
      const std::uint32_t* r1 = r0 + stride;
      const std::uint32_t* r2 = r1 + stride;
      const std::uint32_t* r3 = r2 + stride;
      auto ld = [](const std::uint32_t* p) { return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p)); };
      a00 = dot4(a00, ld(r0), tap);
      a01 = dot4(a01, ld(r0 + 8), tap);
      a10 = dot4(a10, ld(r1), tap);
      a11 = dot4(a11, ld(r1 + 8), tap);
      a20 = dot4(a20, ld(r2), tap);
      a21 = dot4(a21, ld(r2 + 8), tap);
      a30 = dot4(a30, ld(r3), tap);
      a31 = dot4(a31, ld(r3 + 8), tap);
    }
    auto st = [](std::int32_t* p, __m256i v) { _mm256_storeu_si256(reinterpret_cast<__m256i*>(p), v); };
    st(out + x, a00);
    st(out + x + 8, a01);
    st(out + ostride + x, a10);
    st(out + ostride + x + 8, a11);
    st(out + 2 * ostride + x, a20);
    st(out + 2 * ostride + x + 8, a21);
    st(out + 3 * ostride + x, a30);
    st(out + 3 * ostride + x + 8, a31);
  }
  // A last column of at most 8 outputs (a narrow window's scan): half the work of a full step.
  if (x < nx) {
    __m256i a0 = _mm256_setzero_si256(), a1 = a0, a2 = a0, a3 = a0;
    for (std::size_t k = 0; k < nq; ++k) {
      const __m256i tap = _mm256_set1_epi32(t.taps[k]);
      const std::uint32_t* r0 = qr + static_cast<std::size_t>(y0 + t.dy[k]) * stride + t.dx[k] + x;
      auto ld = [](const std::uint32_t* p) { return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p)); };
      a0 = dot4(a0, ld(r0), tap);
      a1 = dot4(a1, ld(r0 + stride), tap);
      a2 = dot4(a2, ld(r0 + 2 * stride), tap);
      a3 = dot4(a3, ld(r0 + 3 * stride), tap);
    }
    auto st = [](std::int32_t* p, __m256i v) { _mm256_storeu_si256(reinterpret_cast<__m256i*>(p), v); };
    st(out + x, a0);
    st(out + ostride + x, a1);
    st(out + 2 * ostride + x, a2);
    st(out + 3 * ostride + x, a3);
  }
}

}  // namespace cell::vision::detail
