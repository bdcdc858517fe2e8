// AVX2 score kernels. This file alone is compiled with -mavx2; it is only entered after
// __builtin_cpu_supports("avx2") said yes. Results equal the scalar kernels exactly (integer sums).
#include <immintrin.h>

#include "kernels.hpp"

namespace cell::vision::detail {
namespace {

std::int64_t hsum_epi32(__m256i v) {
  // Widen to 64 bits before adding so a lane near 2^31 cannot wrap.
  const __m256i lo = _mm256_cvtepi32_epi64(_mm256_castsi256_si128(v));
  const __m256i hi = _mm256_cvtepi32_epi64(_mm256_extracti128_si256(v, 1));
  const __m256i s = _mm256_add_epi64(lo, hi);
  alignas(32) std::int64_t a[4];
  _mm256_store_si256(reinterpret_cast<__m256i*>(a), s);
  return a[0] + a[1] + a[2] + a[3];
}

std::int64_t hsum_epi64(__m256i v) {
  alignas(32) std::int64_t a[4];
  _mm256_store_si256(reinterpret_cast<__m256i*>(a), v);
  return a[0] + a[1] + a[2] + a[3];
}

// A 128-bit value in the low half, zeros above (a plain cast leaves the upper half undefined).
__m256i zext(__m128i v) { return _mm256_inserti128_si256(_mm256_setzero_si256(), v, 0); }

__m128i load8(const std::uint8_t* p) { return _mm_loadl_epi64(reinterpret_cast<const __m128i*>(p)); }
__m128i load16(const std::uint8_t* p) { return _mm_loadu_si128(reinterpret_cast<const __m128i*>(p)); }
__m256i load32(const std::uint8_t* p) { return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p)); }

// Each madd adds at most 2*255*255 to an int32 lane; flushing every 4096 blocks keeps lanes < 2^31.
constexpr int kFlushBlocks = 4096;

void sums_avx2(const SpanTemplate& t, const std::uint8_t* img, std::size_t stride, Sums& out) {
  const __m256i zero = _mm256_setzero_si256();
  __m256i ti = zero, ii = zero, si = zero;  // ti, ii: int32 lanes; si: int64 lanes (from sad)
  std::int64_t ti64 = 0, ii64 = 0, tail_ti = 0, tail_i = 0, tail_ii = 0;
  int blocks = 0;
  for (const Span& sp : t.spans) {
    const std::uint8_t* p = img + static_cast<std::size_t>(sp.dy) * stride + sp.dx;
    const std::uint8_t* tp = t.t.data() + sp.off;
    const std::uint8_t* mp = t.m.data() + sp.off;
    int k = 0;
    for (; k + 32 <= sp.len; k += 32) {
      const __m256i v = load32(p + k), tv = load32(tp + k), mv = load32(mp + k);
      const __m256i vm = _mm256_and_si256(v, mv);
      const __m256i v_lo = _mm256_unpacklo_epi8(v, zero), v_hi = _mm256_unpackhi_epi8(v, zero);
      const __m256i t_lo = _mm256_unpacklo_epi8(tv, zero), t_hi = _mm256_unpackhi_epi8(tv, zero);
      const __m256i m_lo = _mm256_unpacklo_epi8(vm, zero), m_hi = _mm256_unpackhi_epi8(vm, zero);
      ti = _mm256_add_epi32(ti, _mm256_add_epi32(_mm256_madd_epi16(v_lo, t_lo), _mm256_madd_epi16(v_hi, t_hi)));
      ii = _mm256_add_epi32(ii, _mm256_add_epi32(_mm256_madd_epi16(v_lo, m_lo), _mm256_madd_epi16(v_hi, m_hi)));
      si = _mm256_add_epi64(si, _mm256_sad_epu8(vm, zero));
      blocks += 2;
    }
    for (; k + 16 <= sp.len; k += 16) {
      const __m256i v = _mm256_cvtepu8_epi16(load16(p + k));
      const __m256i tv = _mm256_cvtepu8_epi16(load16(tp + k));
      const __m128i vm8 = _mm_and_si128(load16(p + k), load16(mp + k));
      const __m256i vm = _mm256_cvtepu8_epi16(vm8);
      ti = _mm256_add_epi32(ti, _mm256_madd_epi16(v, tv));
      ii = _mm256_add_epi32(ii, _mm256_madd_epi16(v, vm));
      si = _mm256_add_epi64(si, zext(_mm_sad_epu8(vm8, _mm_setzero_si128())));
      ++blocks;
    }
    for (; k + 8 <= sp.len; k += 8) {
      const __m128i v = _mm_cvtepu8_epi16(load8(p + k));
      const __m128i tv = _mm_cvtepu8_epi16(load8(tp + k));
      const __m128i vm8 = _mm_and_si128(load8(p + k), load8(mp + k));
      const __m128i vm = _mm_cvtepu8_epi16(vm8);
      ti = _mm256_add_epi32(ti, zext(_mm_madd_epi16(v, tv)));
      ii = _mm256_add_epi32(ii, zext(_mm_madd_epi16(v, vm)));
      si = _mm256_add_epi64(si, zext(_mm_sad_epu8(vm8, _mm_setzero_si128())));
      ++blocks;
    }
    for (; k < sp.len; ++k) {
      const std::int64_t v = p[k];
      const std::int64_t vm = mp[k] ? v : 0;
      tail_ti += v * tp[k];
      tail_i += vm;
      tail_ii += vm * v;
    }
    if (blocks >= kFlushBlocks) {
      ti64 += hsum_epi32(ti);
      ii64 += hsum_epi32(ii);
      ti = ii = zero;
      blocks = 0;
    }
  }
  out.ti = ti64 + hsum_epi32(ti) + tail_ti;
  out.ii = ii64 + hsum_epi32(ii) + tail_ii;
  out.i = hsum_epi64(si) + tail_i;
}

std::int64_t ti_avx2(const SpanTemplate& t, const std::uint8_t* img, std::size_t stride) {
  const __m256i zero = _mm256_setzero_si256();
  __m256i ti = zero;
  std::int64_t ti64 = 0, tail = 0;
  int blocks = 0;
  for (const Span& sp : t.spans) {
    const std::uint8_t* p = img + static_cast<std::size_t>(sp.dy) * stride + sp.dx;
    const std::uint8_t* tp = t.t.data() + sp.off;
    int k = 0;
    for (; k + 32 <= sp.len; k += 32) {
      const __m256i v = load32(p + k), tv = load32(tp + k);
      ti = _mm256_add_epi32(ti, _mm256_add_epi32(
                                    _mm256_madd_epi16(_mm256_unpacklo_epi8(v, zero), _mm256_unpacklo_epi8(tv, zero)),
                                    _mm256_madd_epi16(_mm256_unpackhi_epi8(v, zero), _mm256_unpackhi_epi8(tv, zero))));
      blocks += 2;
    }
    for (; k + 16 <= sp.len; k += 16) {
      ti = _mm256_add_epi32(ti, _mm256_madd_epi16(_mm256_cvtepu8_epi16(load16(p + k)),
                                                  _mm256_cvtepu8_epi16(load16(tp + k))));
      ++blocks;
    }
    for (; k + 8 <= sp.len; k += 8) {
      ti = _mm256_add_epi32(ti, zext(_mm_madd_epi16(_mm_cvtepu8_epi16(load8(p + k)),
                                                                      _mm_cvtepu8_epi16(load8(tp + k)))));
      ++blocks;
    }
    for (; k < sp.len; ++k) tail += static_cast<std::int64_t>(p[k]) * tp[k];
    if (blocks >= kFlushBlocks) {
      ti64 += hsum_epi32(ti);
      ti = zero;
      blocks = 0;
    }
  }
  return ti64 + hsum_epi32(ti) + tail;
}

std::int64_t sad_avx2(const SpanTemplate& t, const std::uint8_t* img, std::size_t stride) {
  // t is 0 where the mask is 0, so |(I & m) - t| is m * |I - t| for a 0/255 mask.
  __m256i acc = _mm256_setzero_si256();
  std::int64_t tail = 0;
  for (const Span& sp : t.spans) {
    const std::uint8_t* p = img + static_cast<std::size_t>(sp.dy) * stride + sp.dx;
    const std::uint8_t* tp = t.t.data() + sp.off;
    const std::uint8_t* mp = t.m.data() + sp.off;
    int k = 0;
    for (; k + 32 <= sp.len; k += 32)
      acc = _mm256_add_epi64(acc, _mm256_sad_epu8(_mm256_and_si256(load32(p + k), load32(mp + k)), load32(tp + k)));
    for (; k + 16 <= sp.len; k += 16)
      acc = _mm256_add_epi64(acc, zext(
                                      _mm_sad_epu8(_mm_and_si128(load16(p + k), load16(mp + k)), load16(tp + k))));
    for (; k + 8 <= sp.len; k += 8)
      acc = _mm256_add_epi64(acc, zext(
                                      _mm_sad_epu8(_mm_and_si128(load8(p + k), load8(mp + k)), load8(tp + k))));
    for (; k < sp.len; ++k) tail += mp[k] ? std::abs(p[k] - tp[k]) : 0;
  }
  return hsum_epi64(acc) + tail;
}

// Register-blocked: 4 output rows x 16 outputs = 8 int32 accumulators; one broadcast tap feeds
// 8 madds. Taps are 2*(T - mean) <= 510 and pixels <= 255, so a madd adds < 2^18 per lane and a
// box of up to 8000 care pixels stays far below 2^31.
void screen_avx2(const PairTemplate& t, const std::int32_t* pr, std::size_t stride, int y0, int nx,
                 std::int32_t* out, std::size_t ostride) {
  const std::size_t np = t.taps.size();
  for (int x = 0; x < nx; x += 16) {
    __m256i a00 = _mm256_setzero_si256(), a01 = a00, a10 = a00, a11 = a00, a20 = a00, a21 = a00, a30 = a00, a31 = a00;
    for (std::size_t k = 0; k < np; ++k) {
      const __m256i tap = _mm256_set1_epi32(t.taps[k]);
      const std::int32_t* r0 = pr + static_cast<std::size_t>(y0 + t.dy[k]) * stride + t.dx[k] + x;
      const std::int32_t* r1 = r0 + stride;
      const std::int32_t* r2 = r1 + stride;
      const std::int32_t* r3 = r2 + stride;
      auto ld = [](const std::int32_t* p) { return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p)); };
      a00 = _mm256_add_epi32(a00, _mm256_madd_epi16(ld(r0), tap));
      a01 = _mm256_add_epi32(a01, _mm256_madd_epi16(ld(r0 + 8), tap));
      a10 = _mm256_add_epi32(a10, _mm256_madd_epi16(ld(r1), tap));
      a11 = _mm256_add_epi32(a11, _mm256_madd_epi16(ld(r1 + 8), tap));
      a20 = _mm256_add_epi32(a20, _mm256_madd_epi16(ld(r2), tap));
      a21 = _mm256_add_epi32(a21, _mm256_madd_epi16(ld(r2 + 8), tap));
      a30 = _mm256_add_epi32(a30, _mm256_madd_epi16(ld(r3), tap));
      a31 = _mm256_add_epi32(a31, _mm256_madd_epi16(ld(r3 + 8), tap));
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
}

const Kernels kAvx2{&sums_avx2, &ti_avx2, &sad_avx2, &screen_avx2, "avx2"};

}  // namespace

const Kernels* avx2_kernels() { return __builtin_cpu_supports("avx2") ? &kAvx2 : nullptr; }

}  // namespace cell::vision::detail
