// The screening kernel with AVX-VNNI (vpdpbusd: four u8 x s8 products added to an int32 lane in
// one instruction). This file alone is compiled with -mavxvnni; it is only entered after
// __builtin_cpu_supports("avxvnni") said yes. Results equal the scalar kernel exactly.
#include "screen_quads.hpp"

namespace cell::vision::detail {

void screen_avx2_vnni(const QuadTemplate& t, const std::uint32_t* qr, std::size_t stride, int y0, int nx,
                      std::int32_t* out, std::size_t ostride) {
  screen_quads(t, qr, stride, y0, nx, out, ostride,
               [](__m256i acc, __m256i pixels, __m256i taps) { return _mm256_dpbusd_avx_epi32(acc, pixels, taps); });
}

}  // namespace cell::vision::detail
