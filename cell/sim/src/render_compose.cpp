// A camera frame from the belt and the parts on it: belt, sprites blended at subpixel positions,
// then the optics (gain, horizontal motion blur, Gaussian noise, 8-bit quantisation).
#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "render_detail.hpp"

namespace cell::sim {
namespace {

// Blends one sprite, bilinearly resampled at a fractional translation. The sprite's premultiplied
// planes get a zero ring so every frame pixel the sprite touches reads valid samples.
void blend_sprite(cv::Mat& buf, const Sprite& s, cv::Point2d center_in_frame) {
  CV_Assert(s.gray.type() == CV_8UC1 && s.alpha.type() == CV_8UC1 &&
            s.gray.size() == s.alpha.size());
  const double tx = center_in_frame.x - s.center_px.x;
  const double ty = center_in_frame.y - s.center_px.y;
  if (!(std::abs(tx) < 1e9 && std::abs(ty) < 1e9)) return;
  const int ix = static_cast<int>(std::floor(tx));
  const int iy = static_cast<int>(std::floor(ty));
  const auto fx = static_cast<float>(tx - ix);
  const auto fy = static_cast<float>(ty - iy);
  // Frame pixel x reads padded sprite columns x - ix (weight fx) and x - ix + 1 (weight 1 - fx).
  const int x0 = std::max(0, ix), x1 = std::min(buf.cols - 1, ix + s.gray.cols);
  const int y0 = std::max(0, iy), y1 = std::min(buf.rows - 1, iy + s.gray.rows);
  if (x0 > x1 || y0 > y1) return;
  const int nc = x1 - x0 + 2, nr = y1 - y0 + 2;
  std::vector<float> pa(static_cast<std::size_t>(nc * nr) * 2, 0.0f);  // (premult, alpha) pairs
  for (int r = 0; r < nr; ++r) {
    const int sy = y0 - iy + r - 1;
    if (sy < 0 || sy >= s.gray.rows) continue;
    const auto* g = s.gray.ptr<std::uint8_t>(sy);
    const auto* a = s.alpha.ptr<std::uint8_t>(sy);
    float* q = pa.data() + static_cast<std::size_t>(r * nc) * 2;
    for (int c = 0; c < nc; ++c) {
      const int sx = x0 - ix + c - 1;
      if (sx < 0 || sx >= s.gray.cols) continue;
      const float alpha = a[sx] * (1.0f / 255.0f);
      q[2 * c] = g[sx] * alpha;
      q[2 * c + 1] = alpha;
    }
  }
  const float w00 = fx * fy, w01 = (1 - fx) * fy, w10 = fx * (1 - fy), w11 = (1 - fx) * (1 - fy);
  for (int y = y0; y <= y1; ++y) {
    const float* q0 = pa.data() + static_cast<std::size_t>((y - y0) * nc) * 2;
    const float* q1 = q0 + 2 * nc;
    float* o = buf.ptr<float>(y);
    for (int x = x0; x <= x1; ++x) {
      const int c = 2 * (x - x0);
      const float p = w00 * q0[c] + w01 * q0[c + 2] + w10 * q1[c] + w11 * q1[c + 2];
      const float a = w00 * q0[c + 1] + w01 * q0[c + 3] + w10 * q1[c + 1] + w11 * q1[c + 3];
      o[x] = o[x] * (1.0f - a) + p;
    }
  }
}

// Box blur of length len_px along x, centred, with fractional end taps (the exact average of a
// box of that length over each pixel). Borders repeat the edge pixel.
void motion_blur_x(cv::Mat& buf, double len_px) {
  const int k = static_cast<int>(std::ceil(len_px / 2.0 - 0.5));
  if (k <= 0) return;
  cv::Mat kernel(1, 2 * k + 1, CV_32F, cv::Scalar(1.0 / len_px));
  const double end_w = (len_px / 2.0 - k + 0.5) / len_px;
  kernel.at<float>(0, 0) = static_cast<float>(end_w);
  kernel.at<float>(0, 2 * k) = static_cast<float>(end_w);
  const cv::Mat one(1, 1, CV_32F, cv::Scalar(1.0));
  cv::sepFilter2D(buf, buf, CV_32F, kernel, one, cv::Point(-1, -1), 0.0, cv::BORDER_REPLICATE);
}

// Standard normal quantiles at (i + 0.5) / 4096, rescaled to unit variance: a uniform 12-bit draw
// indexes a Gaussian sample (tails end at 3.5 sigma). Small enough to stay in the L1 cache. An
// immutable table, built once (Newton steps on erfc from the previous quantile).
constexpr int kQuantileBits = 12;
constexpr int kQuantiles = 1 << kQuantileBits;

const std::array<float, kQuantiles>& normal_quantiles() {
  static const std::array<float, kQuantiles> table = [] {
    std::array<double, kQuantiles> q{};
    double x = -4.0;
    double sum2 = 0.0;
    for (int i = 0; i < kQuantiles; ++i) {
      const double p = (i + 0.5) / kQuantiles;
      for (int it = 0; it < 60; ++it) {
        const double cdf = 0.5 * std::erfc(-x / std::sqrt(2.0));
        const double pdf = std::exp(-0.5 * x * x) / std::sqrt(2.0 * detail::kPi);
        const double step = (cdf - p) / pdf;
        x -= step;
        if (std::abs(step) < 1e-12) break;
      }
      q[static_cast<std::size_t>(i)] = x;
      sum2 += x * x;
    }
    const double scale = 1.0 / std::sqrt(sum2 / kQuantiles);
    std::array<float, kQuantiles> t{};
    for (std::size_t i = 0; i < t.size(); ++i) t[i] = static_cast<float>(q[i] * scale);
    return t;
  }();
  return table;
}

// One row of noise: sample k of the row comes from 12 bits of a hash of (seed, row, k / 4), so a
// pixel's noise depends only on its place and the seed.
void noise_row(std::uint64_t seed, int y, int cols, float sigma, float* out) {
  const auto& q = normal_quantiles();
  const std::uint64_t row_key = seed + static_cast<std::uint64_t>(y) * 0xd1b54a32d192ed03ULL;
  for (int x = 0; x < cols; x += 4) {
    const std::uint64_t h =
        detail::mix64(row_key + static_cast<std::uint64_t>(x / 4) * 0x9e3779b97f4a7c15ULL);
    const int n = std::min(4, cols - x);
    for (int k = 0; k < n; ++k) {
      out[x + k] =
          sigma * q[static_cast<std::size_t>((h >> (kQuantileBits * k)) & (kQuantiles - 1))];
    }
  }
}

// Gain and noise in place, then rounding (half to even, as cvRound: rounding ties up would bias
// exactly interpolated halves) and saturation to 8 bits.
void finish(cv::Mat& buf, const Optics& optics, cv::Mat& frame) {
  const auto gain = static_cast<float>(optics.gain);
  const auto sigma = static_cast<float>(optics.noise_sigma);
  const std::uint64_t seed = detail::mix64(optics.noise_seed ^ 0x0f1ce5ULL);
  const int cols = buf.cols;
  std::vector<float> noise(static_cast<std::size_t>(cols), 0.0f);
  for (int y = 0; y < buf.rows; ++y) {
    if (sigma > 0) noise_row(seed, y, cols, sigma, noise.data());
    float* __restrict b = buf.ptr<float>(y);
    const float* __restrict n = noise.data();
    for (int x = 0; x < cols; ++x) b[x] = b[x] * gain + n[x];
  }
  buf.convertTo(frame, CV_8UC1);
}

}  // namespace

void compose_frame(const BeltTexture& belt, double belt_offset_px,
                   const std::vector<PlacedSprite>& sprites, const Optics& optics, cv::Mat& frame, int first_row) {
  CV_Assert(frame.type() == CV_8UC1 && !frame.empty() && first_row >= 0 && first_row + frame.rows <= belt.height_px());
  CV_Assert(optics.gain >= 0.0 && optics.noise_sigma >= 0.0 && optics.motion_blur_px >= 0.0);
  cv::Mat buf;
  belt.render_levels(belt_offset_px, frame.cols, frame.rows, buf, first_row);
  for (const auto& placed : sprites) {
    if (placed.sprite != nullptr) blend_sprite(buf, *placed.sprite, placed.center_in_frame_px);
  }
  if (optics.motion_blur_px > 1.0) motion_blur_x(buf, optics.motion_blur_px);
  finish(buf, optics, frame);
}

}  // namespace cell::sim
