// Parts and belts drawn by the tests' own code, independent of the simulator's renderer: each part is
// a shading function of its own coordinates (px from its centre, NaN where the belt shows through),
// placed at an exact pose by supersampling, so a test knows the truth to a hundredth of a pixel.
#pragma once

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace drawn {

constexpr double kBelt = std::numeric_limits<double>::quiet_NaN();

// Grey value of a part at (x, y) px from its centre, template frame; NaN where it is not part.
using Shade = std::function<double(double x, double y)>;

struct Part {
  Shade shade;
  double radius_px = 0;  // every part pixel lies within this of the centre
};

struct Pose {
  double x = 0, y = 0, angle_deg = 0, scale = 1;
};

// A flat washer: a ring between inner_r and outer_r, shaded smoothly from `inner` to `outer` grey.
inline Part washer(double outer_r, double inner_r, double inner = 200, double outer = 150) {
  return {[=](double x, double y) {
            const double r = std::hypot(x, y);
            if (r > outer_r || r < inner_r) return kBelt;
            const double t = (r - inner_r) / (outer_r - inner_r);
            return inner + (outer - inner) * (0.5 - 0.5 * std::cos(std::numbers::pi * t));
          },
          outer_r};
}

// A disc shaded radially (a dome lit from above).
inline Part disc(double r0, double centre = 210, double rim = 140) {
  return {[=](double x, double y) {
            const double r = std::hypot(x, y);
            if (r > r0) return kBelt;
            return rim + (centre - rim) * std::cos(0.5 * std::numbers::pi * r / r0);
          },
          r0};
}

// A regular n-gon of circumradius r with a round hole (a hex nut when n = 6), lit from one side.
inline Part polygon(int n, double r, double hole_r, double value = 185, double slope = 0.4) {
  const double apothem = r * std::cos(std::numbers::pi / n);
  return {[=](double x, double y) {
            const double rr = std::hypot(x, y);
            if (rr < hole_r) return kBelt;
            const double a = std::atan2(y, x);
            const double sector = 2 * std::numbers::pi / n;
            const double local = a - sector * std::floor(a / sector + 0.5);
            if (rr * std::cos(local) > apothem) return kBelt;
            return value + slope * x - 0.2 * slope * y;
          },
          r};
}

// A spur gear: `teeth` trapezoid-ish teeth between root and tip radius, a bore, a faint hub ring.
inline Part gear(int teeth, double root_r, double tip_r, double bore_r, double value = 175) {
  return {[=](double x, double y) {
            const double rr = std::hypot(x, y);
            if (rr < bore_r || rr > tip_r) return kBelt;
            const double phase = std::atan2(y, x) * teeth / (2 * std::numbers::pi);
            const double f = phase - std::floor(phase);                    // 0..1 across one tooth pitch
            const double tooth = std::clamp(2.5 - 6.0 * std::abs(f - 0.5), 0.0, 1.0);  // 1 on the tooth
            if (rr > root_r + tooth * (tip_r - root_r)) return kBelt;
            const double hub = std::abs(rr - 0.5 * (root_r + bore_r)) < 2.0 ? -25.0 : 0.0;
            return value + hub + 0.15 * x;
          },
          tip_r};
}

// A printed label: a light rectangle carrying dark bars and blocks placed from `seed`.
inline Part label(double w, double h, int seed) {
  std::mt19937 rng(static_cast<unsigned>(seed));
  struct Block {
    double x0, y0, x1, y1, v;
  };
  std::vector<Block> blocks;
  std::uniform_real_distribution<double> ux(-w / 2 + 3, w / 2 - 3), uy(-h / 2 + 3, h / 2 - 3), us(2, 0.3 * std::min(w, h)),
      uv(30, 120);
  for (int i = 0; i < 14; ++i) {
    const double x = ux(rng), y = uy(rng), sw = us(rng), sh = 0.5 * us(rng);
    blocks.push_back({x, y, std::min(w / 2 - 2, x + sw), std::min(h / 2 - 2, y + sh), uv(rng)});
  }
  return {[=](double x, double y) {
            if (std::abs(x) > w / 2 || std::abs(y) > h / 2) return kBelt;
            for (const Block& b : blocks)
              if (x >= b.x0 && x < b.x1 && y >= b.y0 && y < b.y1) return b.v;
            return 225.0 - 0.05 * y;
          },
          std::hypot(w, h) / 2};
}

// A low-texture part: a rounded rectangle barely brighter than the belt, with a faint gradient.
inline Part plain_slab(double w, double h, double value = 120) {
  const double rc = 0.2 * std::min(w, h);
  return {[=](double x, double y) {
            const double qx = std::max(0.0, std::abs(x) - (w / 2 - rc)), qy = std::max(0.0, std::abs(y) - (h / 2 - rc));
            if (std::hypot(qx, qy) > rc) return kBelt;
            return value + 0.08 * x;
          },
          std::hypot(w, h) / 2};
}

// A textured patch: the picture `src` (CV_8UC1) sampled bilinearly, its centre at the part's.
inline Part patch(const cv::Mat& src, double w, double h) {
  cv::Mat f;
  src.convertTo(f, CV_32F);
  const double cx = (src.cols - 1) / 2.0, cy = (src.rows - 1) / 2.0;
  return {[=](double x, double y) {
            if (std::abs(x) > w / 2 || std::abs(y) > h / 2) return kBelt;
            const double sx = std::clamp(cx + x, 0.0, f.cols - 1.001), sy = std::clamp(cy + y, 0.0, f.rows - 1.001);
            const int ix = static_cast<int>(sx), iy = static_cast<int>(sy);
            const double ax = sx - ix, ay = sy - iy;
            const float* r0 = f.ptr<float>(iy);
            const float* r1 = f.ptr<float>(iy + 1);
            return (1 - ay) * ((1 - ax) * r0[ix] + ax * r0[ix + 1]) + ay * ((1 - ax) * r1[ix] + ax * r1[ix + 1]);
          },
          std::hypot(w, h) / 2};
}

// A belt: grey `level` with blurred noise of +-`contrast` grey levels (0 = plain), grain `sigma` px.
inline cv::Mat belt(cv::Size size, int seed, double level = 90, double contrast = 25, double sigma = 1.2) {
  cv::Mat out(size, CV_8UC1, cv::Scalar(level));
  if (contrast <= 0) return out;
  cv::RNG rng(static_cast<std::uint64_t>(seed) * 7919u + 17u);
  cv::Mat n(size, CV_32F);
  rng.fill(n, cv::RNG::NORMAL, 0.0, 1.0);
  cv::GaussianBlur(n, n, cv::Size(0, 0), sigma);
  cv::Scalar m, sd;
  cv::meanStdDev(n, m, sd);
  n = n * (contrast / (2.0 * std::max(1e-6, sd[0]))) + level;
  n.convertTo(out, CV_8U);
  return out;
}

// Draws `part` into `scene` at `pose` (pixel centres at integers; angle counter-clockwise as
// cv::getRotationMatrix2D takes it), each pixel the mean of ss x ss samples, the belt already in
// the scene showing wherever the part does not cover it.
inline void place(cv::Mat& scene, const Part& part, const Pose& pose, int ss = 4) {
  const double a = pose.angle_deg * std::numbers::pi / 180.0, c = std::cos(a), s = std::sin(a);
  const double reach = part.radius_px * pose.scale + 2;
  const int x0 = std::max(0, static_cast<int>(std::floor(pose.x - reach)));
  const int x1 = std::min(scene.cols - 1, static_cast<int>(std::ceil(pose.x + reach)));
  const int y0 = std::max(0, static_cast<int>(std::floor(pose.y - reach)));
  const int y1 = std::min(scene.rows - 1, static_cast<int>(std::ceil(pose.y + reach)));
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) {
      double sum = 0;
      int covered = 0;
      for (int j = 0; j < ss; ++j)
        for (int i = 0; i < ss; ++i) {
          const double dx = x - pose.x + (i + 0.5) / ss - 0.5, dy = y - pose.y + (j + 0.5) / ss - 0.5;
          // image = R(template): x' = c x + s y, y' = -s x + c y; so template = R^-1(image).
          const double tx = (c * dx - s * dy) / pose.scale, ty = (s * dx + c * dy) / pose.scale;
          const double v = part.shade(tx, ty);
          if (std::isnan(v)) continue;
          sum += v;
          ++covered;
        }
      if (covered == 0) continue;
      std::uint8_t& px = scene.at<std::uint8_t>(y, x);
      const double belt_share = 1.0 - static_cast<double>(covered) / (ss * ss);
      px = cv::saturate_cast<std::uint8_t>(sum / (ss * ss) + belt_share * px);
    }
}

// The template a user would cut: the part at angle 0 in the middle of a side x side crop of belt.
inline cv::Mat template_of(const Part& part, int side, const cv::Mat& belt_img) {
  cv::Mat t = belt_img(cv::Rect(0, 0, side, side)).clone();
  place(t, part, {(side - 1) / 2.0, (side - 1) / 2.0, 0, 1});
  return t;
}

// Light: out = gain * in + offset, times a vignetting falloff 1 - v * (r / r_corner)^2 about the
// image centre; then Gaussian sensor noise of `noise` grey levels.
inline void light(cv::Mat& img, double gain, double offset, double vignetting, double noise, int seed) {
  cv::Mat f;
  img.convertTo(f, CV_32F, gain, offset);
  if (vignetting > 0) {
    const double cx = (img.cols - 1) / 2.0, cy = (img.rows - 1) / 2.0, rc2 = cx * cx + cy * cy;
    for (int y = 0; y < f.rows; ++y)
      for (int x = 0; x < f.cols; ++x)
        f.at<float>(y, x) *= static_cast<float>(1.0 - vignetting * ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / rc2);
  }
  if (noise > 0) {
    cv::RNG rng(static_cast<std::uint64_t>(seed) * 104729u + 3u);
    cv::Mat n(f.size(), CV_32F);
    rng.fill(n, cv::RNG::NORMAL, 0.0, noise);
    f += n;
  }
  f.convertTo(img, CV_8U);
}

}  // namespace drawn
