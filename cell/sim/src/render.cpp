// Names, nominal sizes and the shared pieces of part rendering (noise, pose, supersampling).
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

#include "cell/sim/render.hpp"
#include "render_detail.hpp"

namespace cell::sim {

const char* to_string(Product product) {
  switch (product) {
    case Product::can:
      return "can";
    case Product::gear:
      return "gear";
  }
  return "unknown";
}

const char* to_string(Defect defect) {
  switch (defect) {
    case Defect::none:
      return "none";
    case Defect::gear_missing_tooth:
      return "gear_missing_tooth";
    case Defect::gear_notch:
      return "gear_notch";
    case Defect::gear_crack:
      return "gear_crack";
    case Defect::gear_short_shot:
      return "gear_short_shot";
    case Defect::can_dent:
      return "can_dent";
    case Defect::can_torn_label:
      return "can_torn_label";
    case Defect::can_missing_label:
      return "can_missing_label";
    case Defect::can_wrong_label:
      return "can_wrong_label";
  }
  return "unknown";
}

bool defect_applies(Product product, Defect defect) {
  switch (defect) {
    case Defect::none:
      return true;
    case Defect::gear_missing_tooth:
    case Defect::gear_notch:
    case Defect::gear_crack:
    case Defect::gear_short_shot:
      return product == Product::gear;
    case Defect::can_dent:
    case Defect::can_torn_label:
    case Defect::can_missing_label:
    case Defect::can_wrong_label:
      return product == Product::can;
  }
  return false;
}

PartSizeMm nominal_size(Product product) {
  switch (product) {
    case Product::can:
      return {66.0, 115.0};
    case Product::gear:
      return {20.0, 20.0};
  }
  return {0.0, 0.0};
}

Sprite render_part(const PartLook& look, double px_per_mm) {
  // Above ~12 px/mm a can's supersampled canvas passes 100 MB; the cell's cameras see 1-6 px/mm.
  if (!(px_per_mm > 0.0 && px_per_mm <= kMaxPxPerMm)) {
    throw std::invalid_argument("render_part: px_per_mm must be in (0, 12]");
  }
  if (!defect_applies(look.product, look.defect)) {
    throw std::invalid_argument(std::string("render_part: defect ") + to_string(look.defect) +
                                " does not apply to product " + to_string(look.product));
  }
  return look.product == Product::gear ? detail::render_gear(look, px_per_mm)
                                       : detail::render_can(look, px_per_mm);
}

namespace detail {

namespace {

double lattice(std::int64_t ix, std::int64_t iy, std::uint64_t seed) {
  const std::uint64_t h =
      mix64(seed ^ mix64(static_cast<std::uint64_t>(ix) * 0x632be59bd9b4e019ULL +
                         static_cast<std::uint64_t>(iy)));
  return static_cast<double>(h >> 11) * 0x1.0p-52 - 1.0;  // [-1, 1)
}

double fade(double t) { return t * t * (3.0 - 2.0 * t); }

}  // namespace

double value_noise(double x, double y, std::uint64_t seed) {
  const double fx = std::floor(x);
  const double fy = std::floor(y);
  const auto ix = static_cast<std::int64_t>(fx);
  const auto iy = static_cast<std::int64_t>(fy);
  const double tx = fade(x - fx);
  const double ty = fade(y - fy);
  const double a = lattice(ix, iy, seed) + tx * (lattice(ix + 1, iy, seed) - lattice(ix, iy, seed));
  const double b =
      lattice(ix, iy + 1, seed) + tx * (lattice(ix + 1, iy + 1, seed) - lattice(ix, iy + 1, seed));
  return a + ty * (b - a);
}

double value_noise_1d(double x, std::uint64_t seed, int period) {
  const double fx = std::floor(x);
  auto i0 = static_cast<std::int64_t>(fx);
  auto i1 = i0 + 1;
  if (period > 0) {
    i0 = ((i0 % period) + period) % period;
    i1 = ((i1 % period) + period) % period;
  }
  const double t = fade(x - fx);
  const double a = lattice(i0, 0, seed);
  return a + t * (lattice(i1, 0, seed) - a);
}

Pose make_pose(double px_per_mm, double angle_deg, double half_u_mm, double half_v_mm,
               cv::Size& sprite_size, bool round_part) {
  Pose pose(px_per_mm, angle_deg, {0.0, 0.0});
  double ex = std::abs(pose.cos_a) * half_u_mm + std::abs(pose.sin_a) * half_v_mm;
  double ey = std::abs(pose.sin_a) * half_u_mm + std::abs(pose.cos_a) * half_v_mm;
  if (round_part) ex = ey = half_u_mm;
  constexpr double kMarginPx = 3.0;  // keeps the outer ring transparent after anti-aliasing
  const int hx = static_cast<int>(std::ceil(ex * px_per_mm + kMarginPx));
  const int hy = static_cast<int>(std::ceil(ey * px_per_mm + kMarginPx));
  sprite_size = cv::Size(2 * hx + 1, 2 * hy + 1);
  pose.center_px = cv::Point2d(hx, hy);
  return pose;
}

Sprite downsample(const Canvas& canvas, cv::Point2d center_px) {
  Canvas premult{cv::Mat(), canvas.coverage};
  cv::multiply(canvas.gray, canvas.coverage, premult.gray);
  return downsample_premultiplied(premult, center_px);
}

Sprite downsample_premultiplied(const Canvas& canvas, cv::Point2d center_px) {
  const cv::Size small(canvas.gray.cols / kSupersample, canvas.gray.rows / kSupersample);
  Sprite s;
  s.gray.create(small, CV_8UC1);
  s.alpha.create(small, CV_8UC1);
  downsample_band(canvas, s, 0);
  s.center_px = center_px;
  return s;
}

void downsample_band(const Canvas& band, Sprite& sprite, int first_row) {
  const cv::Size small(band.gray.cols / kSupersample, band.gray.rows / kSupersample);
  CV_Assert(small.width == sprite.gray.cols && first_row + small.height <= sprite.gray.rows);
  cv::Mat p_small;
  cv::Mat a_small;
  cv::resize(band.gray, p_small, small, 0, 0, cv::INTER_AREA);
  cv::resize(band.coverage, a_small, small, 0, 0, cv::INTER_AREA);
  for (int y = 0; y < small.height; ++y) {
    const float* p = p_small.ptr<float>(y);
    const float* a = a_small.ptr<float>(y);
    auto* g8 = sprite.gray.ptr<std::uint8_t>(first_row + y);
    auto* a8 = sprite.alpha.ptr<std::uint8_t>(first_row + y);
    for (int x = 0; x < small.width; ++x) {
      const float cov = std::clamp(a[x], 0.0f, 1.0f);
      a8[x] = cv::saturate_cast<std::uint8_t>(cov * 255.0f);
      g8[x] = cov > 1e-4f ? cv::saturate_cast<std::uint8_t>(p[x] / cov) : std::uint8_t{0};
    }
  }
}

cv::Rect box_of_points(const Pose& pose, const std::vector<cv::Point2d>& local_mm, double pad_px,
                       cv::Size sprite_size) {
  if (local_mm.empty()) return {};
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const auto& p : local_mm) {
    const cv::Point2d q = pose.to_px(p.x, p.y);
    x0 = std::min(x0, q.x);
    y0 = std::min(y0, q.y);
    x1 = std::max(x1, q.x);
    y1 = std::max(y1, q.y);
  }
  const int bx0 = static_cast<int>(std::floor(x0 - pad_px));
  const int by0 = static_cast<int>(std::floor(y0 - pad_px));
  const int bx1 = static_cast<int>(std::ceil(x1 + pad_px));
  const int by1 = static_cast<int>(std::ceil(y1 + pad_px));
  const cv::Rect box(bx0, by0, bx1 - bx0 + 1, by1 - by0 + 1);
  return box & cv::Rect(0, 0, sprite_size.width, sprite_size.height);
}

}  // namespace detail
}  // namespace cell::sim
