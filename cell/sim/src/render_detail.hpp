#pragma once
// Internals shared by the renderer's translation units: seeded randomness, value noise, the part's
// pose in the sprite and the 4x supersampling canvas.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <vector>

#include <opencv2/core.hpp>

#include "cell/sim/render.hpp"

namespace cell::sim::detail {

inline constexpr int kSupersample = 4;
inline constexpr double kPi = std::numbers::pi;

// SplitMix64 finaliser: a good 64-bit mix, used both as a counter-based hash and as a generator.
constexpr std::uint64_t mix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

// A tiny seeded generator whose results do not depend on the standard library's distributions
// (those differ between implementations; ours must reproduce bit for bit).
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : state_(mix64(seed ^ 0x5eedULL)) {}
  std::uint64_t next() {
    state_ += 0x9e3779b97f4a7c15ULL;
    return mix64(state_);
  }
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }  // [0, 1)
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  int uniform_int(int lo, int hi_inclusive) {
    return lo + static_cast<int>(next() % static_cast<std::uint64_t>(hi_inclusive - lo + 1));
  }
  double normal() {  // Box-Muller; fine for the few draws rendering needs
    const double u1 = 1.0 - uniform();
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * kPi * u2);
  }

 private:
  std::uint64_t state_;
};

// Smooth value noise in [-1, 1] on a unit lattice, seeded.
double value_noise(double x, double y, std::uint64_t seed);
// 1-D variant (periodic with the given integer period when period > 0).
double value_noise_1d(double x, std::uint64_t seed, int period = 0);

inline double smoothstep(double e0, double e1, double x) {
  const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}

// Where the part sits in its sprite: part-local millimetres (u along the part's own x, v along its
// own y) <-> sprite pixels. Positive angles turn counter-clockwise in the image (y down).
struct Pose {
  double px_per_mm;
  double cos_a, sin_a;
  cv::Point2d center_px;

  Pose(double ppm, double angle_deg, cv::Point2d center)
      : px_per_mm(ppm),
        cos_a(std::cos(angle_deg * kPi / 180.0)),
        sin_a(std::sin(angle_deg * kPi / 180.0)),
        center_px(center) {}
  cv::Point2d to_px(double u_mm, double v_mm) const {
    return {center_px.x + px_per_mm * (cos_a * u_mm + sin_a * v_mm),
            center_px.y + px_per_mm * (-sin_a * u_mm + cos_a * v_mm)};
  }
  // A part-local direction expressed in the image (world) frame.
  cv::Point2d to_world_dir(double du, double dv) const {
    return {cos_a * du + sin_a * dv, -sin_a * du + cos_a * dv};
  }
};

// Sprite sized to hold a part whose local extent is +-half_u x +-half_v at the pose's angle (or,
// for a round part, a circle of radius half_u whatever the angle), with the part centre on a pixel
// centre.
Pose make_pose(double px_per_mm, double angle_deg, double half_u_mm, double half_v_mm,
               cv::Size& sprite_size, bool round_part = false);

// What a shader returns for one supersample.
struct Sample {
  float gray = 0.0f;      // 0..255
  float coverage = 0.0f;  // 0..1
};

// The supersampled canvas: gray and coverage at kSupersample x the sprite resolution.
struct Canvas {
  cv::Mat gray;      // CV_32FC1
  cv::Mat coverage;  // CV_32FC1
};

// Calls shade(u_mm, v_mm, world_dx_mm, world_dy_mm) for every supersample of the sprite. world_d*
// is the sample's offset from the part centre in the image frame (lighting is fixed in the world).
template <class Shade>
Canvas supersample(const Pose& pose, cv::Size sprite_size, Shade&& shade) {
  const int w = sprite_size.width * kSupersample;
  const int h = sprite_size.height * kSupersample;
  Canvas c{cv::Mat(h, w, CV_32FC1), cv::Mat(h, w, CV_32FC1)};
  const double step = 1.0 / (kSupersample * pose.px_per_mm);  // mm per supersample
  for (int j = 0; j < h; ++j) {
    const double y_px = (j + 0.5) / kSupersample - 0.5;
    const double dy = (y_px - pose.center_px.y) / pose.px_per_mm;
    const double x0_px = 0.5 / kSupersample - 0.5;
    double dx = (x0_px - pose.center_px.x) / pose.px_per_mm;
    float* g = c.gray.ptr<float>(j);
    float* a = c.coverage.ptr<float>(j);
    for (int i = 0; i < w; ++i, dx += step) {
      const double u = pose.cos_a * dx - pose.sin_a * dy;
      const double v = pose.sin_a * dx + pose.cos_a * dy;
      const Sample s = shade(u, v, dx, dy);
      g[i] = s.gray;
      a[i] = s.coverage;
    }
  }
  return c;
}

// Area-averages the canvas down to the sprite (premultiplied, so edges blend right) and quantises.
Sprite downsample(const Canvas& canvas, cv::Point2d center_px);
// The same for a canvas whose gray plane already holds gray * coverage.
Sprite downsample_premultiplied(const Canvas& canvas, cv::Point2d center_px);
// One horizontal band of a premultiplied canvas (a multiple of kSupersample rows) into the sprite
// rows from first_row on; the sprite's planes are already allocated.
void downsample_band(const Canvas& band, Sprite& sprite, int first_row);

// Bounding box in sprite pixels of part-local points, grown by pad_px and clipped to the sprite.
cv::Rect box_of_points(const Pose& pose, const std::vector<cv::Point2d>& local_mm, double pad_px,
                       cv::Size sprite_size);

Sprite render_gear(const PartLook& look, double px_per_mm);
Sprite render_can(const PartLook& look, double px_per_mm);

}  // namespace cell::sim::detail
