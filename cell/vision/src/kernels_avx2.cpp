// AVX2 score kernels. This file alone is compiled with -mavx2; it is only entered after
// __builtin_cpu_supports("avx2") said yes. Results equal the scalar kernels exactly (integer sums).
#include <immintrin.h>

#include <algorithm>

#include "kernels.hpp"
#include "screen_quads.hpp"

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

// A span's last 1..7 pixels past its 8-pixel blocks, as one more block over its last 8 pixels
// whose template and mask lanes before the new ones are zeroed: a span that fills a pose's
// trimmed box has no room to be padded to a multiple of 8, and a scalar tail on every row cost the
// search a third more. The sums stay exact and equal to the scalar kernels'.
alignas(16) constexpr std::uint8_t kTailKeep[16] = {0, 0, 0, 0, 0, 0, 0, 0, 255, 255, 255, 255, 255, 255, 255, 255};
// The lanes of the last 8-pixel block that are new when `left` (1..7) pixels remain.
__m128i tail_keep(int left) { return load8(kTailKeep + left); }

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
    if (k < sp.len && sp.len >= 8) {
      const int b = sp.len - 8;
      const __m128i keep = tail_keep(sp.len - k);
      const __m128i v8 = load8(p + b);
      const __m128i vm8 = _mm_and_si128(v8, _mm_and_si128(load8(mp + b), keep));
      const __m128i v = _mm_cvtepu8_epi16(v8), vm = _mm_cvtepu8_epi16(vm8);
      const __m128i tv = _mm_cvtepu8_epi16(_mm_and_si128(load8(tp + b), keep));
      ti = _mm256_add_epi32(ti, zext(_mm_madd_epi16(v, tv)));
      ii = _mm256_add_epi32(ii, zext(_mm_madd_epi16(v, vm)));
      si = _mm256_add_epi64(si, zext(_mm_sad_epu8(vm8, _mm_setzero_si128())));
      ++blocks;
      k = sp.len;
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
    if (k < sp.len && sp.len >= 8) {
      const int b = sp.len - 8;
      ti = _mm256_add_epi32(ti, zext(_mm_madd_epi16(_mm_cvtepu8_epi16(load8(p + b)),
                                                    _mm_cvtepu8_epi16(_mm_and_si128(load8(tp + b), tail_keep(sp.len - k))))));
      ++blocks;
      k = sp.len;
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
    if (k < sp.len && sp.len >= 8) {
      const int b = sp.len - 8;
      const __m128i keep = tail_keep(sp.len - k);
      acc = _mm256_add_epi64(acc, zext(_mm_sad_epu8(_mm_and_si128(load8(p + b), _mm_and_si128(load8(mp + b), keep)),
                                                    _mm_and_si128(load8(tp + b), keep))));
      k = sp.len;
    }
    for (; k < sp.len; ++k) tail += mp[k] ? std::abs(p[k] - tp[k]) : 0;
  }
  return hsum_epi64(acc) + tail;
}

void screen_avx2(const QuadTemplate& t, const std::uint32_t* qr, std::size_t stride, int y0, int nx,
                 std::int32_t* out, std::size_t ostride) {
  const __m256i ones = _mm256_set1_epi16(1);
  screen_quads(t, qr, stride, y0, nx, out, ostride, [ones](__m256i acc, __m256i pixels, __m256i taps) {
    return _mm256_add_epi32(acc, _mm256_madd_epi16(_mm256_maddubs_epi16(pixels, taps), ones));
  });
}

void update_best_avx2(const std::int32_t* num, const float* inv, float scale, int n, float* best, int* pose, int p) {
  const __m256 sc = _mm256_set1_ps(scale);
  const __m256i pv = _mm256_set1_epi32(p);
  int x = 0;
  for (; x + 8 <= n; x += 8) {
    const __m256 v = _mm256_mul_ps(_mm256_mul_ps(_mm256_cvtepi32_ps(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(num + x))), sc),
                                   _mm256_loadu_ps(inv + x));
    const __m256 b = _mm256_loadu_ps(best + x);
    const __m256 gt = _mm256_cmp_ps(v, b, _CMP_GT_OQ);
    _mm256_storeu_ps(best + x, _mm256_blendv_ps(b, v, gt));
    const __m256i po = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(pose + x));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(pose + x), _mm256_blendv_epi8(po, pv, _mm256_castps_si256(gt)));
  }
  for (; x < n; ++x) {
    const float v = static_cast<float>(num[x]) * scale * inv[x];
    if (v > best[x]) {
      best[x] = v;
      pose[x] = p;
    }
  }
}

// Exact window statistics, 16 then 8 outputs per step, the care sums in int32 lanes (at most
// kMaxCare32 care pixels of 255^2 each fit; a larger top level takes the scalar int64 sums).
constexpr std::int64_t kMaxCare32 = 0x7fffffff / (255 * 255);

// Four outputs' 1 / sd from their care sums (inv_sd_of, lane by lane: the same double operations).
inline __m128 inv_sd_of_avx2(__m128i s1i, __m128i s2i, __m256d care, __m256d flat) {
  const __m256d s1 = _mm256_cvtepi32_pd(s1i), s2 = _mm256_cvtepi32_pd(s2i);
  const __m256d d = _mm256_sub_pd(_mm256_mul_pd(care, s2), _mm256_mul_pd(s1, s1));
  const __m256d r = _mm256_div_pd(care, _mm256_sqrt_pd(d));
  return _mm256_cvtpd_ps(_mm256_and_pd(_mm256_cmp_pd(d, flat, _CMP_GT_OQ), r));
}

inline void store_inv_sd8(__m256i s1, __m256i s2, __m256d care, __m256d flat, float* out) {
  _mm_storeu_ps(out, inv_sd_of_avx2(_mm256_castsi256_si128(s1), _mm256_castsi256_si128(s2), care, flat));
  _mm_storeu_ps(out + 4, inv_sd_of_avx2(_mm256_extracti128_si256(s1, 1), _mm256_extracti128_si256(s2, 1), care, flat));
}

inline __m256i run_sum8(const std::int32_t* p, std::size_t len) {
  return _mm256_sub_epi32(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(p + len)),
                          _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p)));
}

void care_inv_sd_avx2(const CareRows& runs, const std::int32_t* pre1, const std::int32_t* pre2, std::size_t pw, int y,
                      int x0, int n, float* inv) {
  int i = 0;
  if (runs.care <= kMaxCare32) {
    const double c = static_cast<double>(runs.care);
    const __m256d care = _mm256_set1_pd(c), flat = _mm256_set1_pd(0.25 * c * c);
    auto row_offset = [&](const CareRun& r) {
      return static_cast<std::size_t>(y + r.dy) * pw + static_cast<std::size_t>(x0 + i + r.dx);
    };
    for (; i + 16 <= n; i += 16) {
      __m256i a1 = _mm256_setzero_si256(), b1 = a1, a2 = a1, b2 = a1;
      for (std::size_t k = 0; k < runs.count; ++k) {
        const std::size_t o = row_offset(runs.runs[k]), len = static_cast<std::size_t>(runs.runs[k].len);
        a1 = _mm256_add_epi32(a1, run_sum8(pre1 + o, len));
        b1 = _mm256_add_epi32(b1, run_sum8(pre1 + o + 8, len));
        a2 = _mm256_add_epi32(a2, run_sum8(pre2 + o, len));
        b2 = _mm256_add_epi32(b2, run_sum8(pre2 + o + 8, len));
      }
      store_inv_sd8(a1, a2, care, flat, inv + i);
      store_inv_sd8(b1, b2, care, flat, inv + i + 8);
    }
    // The last outputs as one block of 8 ending at n (it may redo some: they come out the same).
    while (i < n && n >= 8) {
      i = std::min(i, n - 8);
      __m256i a1 = _mm256_setzero_si256(), a2 = a1;
      for (std::size_t k = 0; k < runs.count; ++k) {
        const std::size_t o = row_offset(runs.runs[k]), len = static_cast<std::size_t>(runs.runs[k].len);
        a1 = _mm256_add_epi32(a1, run_sum8(pre1 + o, len));
        a2 = _mm256_add_epi32(a2, run_sum8(pre2 + o, len));
      }
      store_inv_sd8(a1, a2, care, flat, inv + i);
      i += 8;
    }
  }
  care_inv_sd_scalar_from(runs, pre1, pre2, pw, y, x0, i, n, inv);
}

// 16 outputs per step: even/odd bytes of three overlapping loads give the five taps.
void pyr_row_h_avx2(const std::uint8_t* s, int w, std::uint16_t* o, int dw) {
  const __m256i lo = _mm256_set1_epi16(0x00ff);
  // Vector outputs x need s[2x - 2 .. 2x + 33] inside the row.
  const int first = 1, last = (w - 34) / 2;  // inclusive start of the last full step
  auto edge = [&](int xx) {
    const int cc = 2 * xx;
    o[xx] = static_cast<std::uint16_t>(s[reflect101(cc - 2, w)] + 4 * s[reflect101(cc - 1, w)] + 6 * s[reflect101(cc, w)] +
                                       4 * s[reflect101(cc + 1, w)] + s[reflect101(cc + 2, w)]);
  };
  if (dw > 0) edge(0);  // reflects on the left
  int x = first;
  for (; x <= last; x += 16) {
    const __m256i a = load32(s + 2 * x - 2), b = load32(s + 2 * x), c = load32(s + 2 * x + 2);
    const __m256i e1 = _mm256_and_si256(a, lo), o1 = _mm256_srli_epi16(a, 8);
    const __m256i e2 = _mm256_and_si256(b, lo), o2 = _mm256_srli_epi16(b, 8);
    const __m256i e3 = _mm256_and_si256(c, lo);
    const __m256i four = _mm256_slli_epi16(_mm256_add_epi16(o1, o2), 2);
    const __m256i six = _mm256_add_epi16(_mm256_slli_epi16(e2, 2), _mm256_slli_epi16(e2, 1));
    const __m256i r = _mm256_add_epi16(_mm256_add_epi16(e1, e3), _mm256_add_epi16(four, six));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(o + x), r);
  }
  for (; x < dw; ++x) edge(x);  // the rest, right border included
}

void pyr_row_v_avx2(const std::uint16_t* const r[5], int dw, std::uint8_t* o) {
  const __m256i half = _mm256_set1_epi16(128);
  int x = 0;
  auto ld = [](const std::uint16_t* p) { return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p)); };
  for (; x + 16 <= dw; x += 16) {
    // At most 16 * 4080 + 128 < 2^16: unsigned 16-bit lanes do not wrap.
    const __m256i a = _mm256_add_epi16(ld(r[0] + x), ld(r[4] + x));
    const __m256i b = _mm256_slli_epi16(_mm256_add_epi16(ld(r[1] + x), ld(r[3] + x)), 2);
    const __m256i m = ld(r[2] + x);
    const __m256i c = _mm256_add_epi16(_mm256_slli_epi16(m, 2), _mm256_slli_epi16(m, 1));
    const __m256i sum = _mm256_srli_epi16(_mm256_add_epi16(_mm256_add_epi16(a, b), _mm256_add_epi16(c, half)), 8);
    const __m256i packed = _mm256_permute4x64_epi64(_mm256_packus_epi16(sum, sum), 0x08);
    _mm_storeu_si128(reinterpret_cast<__m128i*>(o + x), _mm256_castsi256_si128(packed));
  }
  for (; x < dw; ++x)
    o[x] = static_cast<std::uint8_t>((r[0][x] + 4 * r[1][x] + 6 * r[2][x] + 4 * r[3][x] + r[4][x] + 128) >> 8);
}

double hsum_ps(__m256 v) {
  alignas(32) float a[8];
  _mm256_store_ps(a, v);
  double s = 0;
  for (float f : a) s += f;
  return s;
}

// Bilinear samples of the image at eight points (sx, sy), each with a pixel right of and below it
// inside the image: two 32-bit gathers (four bytes of each of the two rows) per point.
__m256 bilinear8(const std::uint8_t* img, std::size_t stride, __m256 sx, __m256 sy) {
  const __m256i byte = _mm256_set1_epi32(0xFF);
  const int* row0 = reinterpret_cast<const int*>(img);
  const int* row1 = reinterpret_cast<const int*>(img + stride);
  const __m256i ix = _mm256_cvttps_epi32(sx), iy = _mm256_cvttps_epi32(sy);
  const __m256 ax = _mm256_sub_ps(sx, _mm256_cvtepi32_ps(ix)), ay = _mm256_sub_ps(sy, _mm256_cvtepi32_ps(iy));
  const __m256i off = _mm256_add_epi32(_mm256_mullo_epi32(iy, _mm256_set1_epi32(static_cast<int>(stride))), ix);
  const __m256i g0 = _mm256_i32gather_epi32(row0, off, 1), g1 = _mm256_i32gather_epi32(row1, off, 1);
  auto lo = [&](__m256i g) { return _mm256_cvtepi32_ps(_mm256_and_si256(g, byte)); };
  auto hi = [&](__m256i g) { return _mm256_cvtepi32_ps(_mm256_and_si256(_mm256_srli_epi32(g, 8), byte)); };
  const __m256 p00 = lo(g0), p01 = hi(g0), p10 = lo(g1), p11 = hi(g1);
  const __m256 top = _mm256_add_ps(p00, _mm256_mul_ps(ax, _mm256_sub_ps(p01, p00)));
  const __m256 bottom = _mm256_add_ps(p10, _mm256_mul_ps(ax, _mm256_sub_ps(p11, p10)));
  return _mm256_add_ps(top, _mm256_mul_ps(ay, _mm256_sub_ps(bottom, top)));
}

// Eight points at a time: two 32-bit gathers per point (four bytes of its two rows), bilinear in
// float lanes. Lane sums stay small enough for float: v is centred on 128 and sd has zero mean.
void refine_sums_avx2(const RefinePoints& p, const float w[6], const std::uint8_t* img, std::size_t stride,
                      RefineSums& out) {
  const __m256 w0 = _mm256_set1_ps(w[0]), w1 = _mm256_set1_ps(w[1]), w2 = _mm256_set1_ps(w[2]);
  const __m256 w3 = _mm256_set1_ps(w[3]), w4 = _mm256_set1_ps(w[4]), w5 = _mm256_set1_ps(w[5]);
  const __m256 c128 = _mm256_set1_ps(128.0f);
  __m256 sv = _mm256_setzero_ps(), svv = sv, svt = sv;
  __m256 sd[4] = {sv, sv, sv, sv};
  std::size_t i = 0;
  for (; i + 8 <= p.n; i += 8) {
    const __m256 px = _mm256_loadu_ps(p.px + i), py = _mm256_loadu_ps(p.py + i);
    const __m256 x = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(w0, px), _mm256_mul_ps(w1, py)), w2);
    const __m256 y = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(w3, px), _mm256_mul_ps(w4, py)), w5);
    const __m256 v = _mm256_sub_ps(bilinear8(img, stride, x, y), c128);
    sv = _mm256_add_ps(sv, v);
    svv = _mm256_add_ps(svv, _mm256_mul_ps(v, v));
    svt = _mm256_add_ps(svt, _mm256_mul_ps(v, _mm256_loadu_ps(p.t + i)));
    for (int k = 0; k < p.np; ++k) sd[k] = _mm256_add_ps(sd[k], _mm256_mul_ps(v, _mm256_loadu_ps(p.sd[k] + i)));
  }
  out.v += hsum_ps(sv);
  out.vv += hsum_ps(svv);
  out.vt += hsum_ps(svt);
  for (int k = 0; k < p.np; ++k) out.vsd[k] += hsum_ps(sd[k]);
  refine_sums_scalar_from(p, i, w, img, stride, out);
}

// Eight output pixels at a time where a whole row's samples lie inside the image with room for the
// four-byte gathers (the map is affine, so the row's two ends decide); other rows, and a row's last
// few pixels, by the scalar kernel, whose float arithmetic this repeats operation for operation.
void warp_bilinear_avx2(const cv::Mat& img8u, const float w[6], cv::Mat& out8u) {
  const int vec_end = out8u.cols - out8u.cols % 8;
  const float safe_x = static_cast<float>(img8u.cols - 4), safe_y = static_cast<float>(img8u.rows - 2);
  const __m256 w0 = _mm256_set1_ps(w[0]), w3 = _mm256_set1_ps(w[3]);
  const __m256 lane = _mm256_setr_ps(0, 1, 2, 3, 4, 5, 6, 7), half = _mm256_set1_ps(0.5f);
  for (int y = 0; y < out8u.rows; ++y) {
    const float fy = static_cast<float>(y);
    const float last = static_cast<float>(std::max(0, vec_end - 1));
    const float xa = w[1] * fy + w[2], ya = w[4] * fy + w[5];
    const float xs[2] = {w[0] * 0.0f + xa, w[0] * last + xa}, ys[2] = {w[3] * 0.0f + ya, w[3] * last + ya};
    const bool inside = vec_end > 0 && std::min(xs[0], xs[1]) >= 0 && std::max(xs[0], xs[1]) < safe_x &&
                        std::min(ys[0], ys[1]) >= 0 && std::max(ys[0], ys[1]) < safe_y;
    if (!inside) {
      warp_bilinear_scalar_rows(img8u, w, out8u, y, y + 1, 0);
      continue;
    }
    const __m256 row_x = _mm256_set1_ps(w[1] * fy), row_y = _mm256_set1_ps(w[4] * fy);
    const __m256 c2 = _mm256_set1_ps(w[2]), c5 = _mm256_set1_ps(w[5]);
    std::uint8_t* o = out8u.ptr<std::uint8_t>(y);
    for (int x = 0; x < vec_end; x += 8) {
      const __m256 fx = _mm256_add_ps(_mm256_set1_ps(static_cast<float>(x)), lane);
      const __m256 sx = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(w0, fx), row_x), c2);
      const __m256 sy = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(w3, fx), row_y), c5);
      const __m256 v = _mm256_add_ps(bilinear8(img8u.data, img8u.step[0], sx, sy), half);
      const __m256i q = _mm256_cvttps_epi32(v);
      // 8 int32 -> 8 bytes (values are 0..255).
      const __m128i q16 = _mm_packus_epi32(_mm256_castsi256_si128(q), _mm256_extracti128_si256(q, 1));
      _mm_storel_epi64(reinterpret_cast<__m128i*>(o + x), _mm_packus_epi16(q16, q16));
    }
    warp_bilinear_scalar_rows(img8u, w, out8u, y, y + 1, vec_end);
  }
}

const Kernels kAvx2{&sums_avx2, &ti_avx2, &sad_avx2, &screen_avx2, &update_best_avx2,
                    &care_inv_sd_avx2, &pyr_row_h_avx2, &pyr_row_v_avx2, &refine_sums_avx2, &warp_bilinear_avx2, "avx2"};
const Kernels kAvx2Vnni{&sums_avx2, &ti_avx2, &sad_avx2, &screen_avx2_vnni, &update_best_avx2,
                        &care_inv_sd_avx2, &pyr_row_h_avx2, &pyr_row_v_avx2, &refine_sums_avx2, &warp_bilinear_avx2, "avx2+avxvnni"};

}  // namespace

const Kernels* avx2_kernels() { return __builtin_cpu_supports("avx2") ? &kAvx2 : nullptr; }
const Kernels* avx2_vnni_kernels() {
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("avxvnni") ? &kAvx2Vnni : nullptr;
}

}  // namespace cell::vision::detail
