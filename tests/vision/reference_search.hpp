// The search's reference, written plainly in double precision and independent of cell/vision's
// kernels: the zero-mean NCC of a template's care pixels with the scene sampled bilinearly at a
// pose (x, y of the template centre, angle as cv::getRotationMatrix2D, scale), every full-resolution
// angle step and integer position over a window, and the continuous maximum from the best of them.
#pragma once

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include <opencv2/core.hpp>

namespace reference {

struct Pose {
  double x = 0, y = 0, angle_deg = 0, scale = 1;
};

// Care pixels of a template as offsets from its centre with their zero-mean values.
struct Points {
  std::vector<double> dx, dy, t;
  double tt = 0;
};

inline Points points_of(const cv::Mat& templ, const cv::Mat& mask) {
  Points p;
  const double cx = (templ.cols - 1) / 2.0, cy = (templ.rows - 1) / 2.0;
  double sum = 0;
  for (int y = 0; y < templ.rows; ++y)
    for (int x = 0; x < templ.cols; ++x)
      if (mask.empty() || mask.at<std::uint8_t>(y, x)) {
        p.dx.push_back(x - cx);
        p.dy.push_back(y - cy);
        p.t.push_back(templ.at<std::uint8_t>(y, x));
        sum += templ.at<std::uint8_t>(y, x);
      }
  const double mean = sum / static_cast<double>(p.t.size());
  for (double& v : p.t) v -= mean, p.tt += v * v;
  return p;
}

inline double bilinear(const cv::Mat& img, double x, double y) {
  const int ix = static_cast<int>(std::floor(x)), iy = static_cast<int>(std::floor(y));
  const double ax = x - ix, ay = y - iy;
  const std::uint8_t* r0 = img.ptr<std::uint8_t>(iy);
  const std::uint8_t* r1 = img.ptr<std::uint8_t>(iy + 1);
  return (1 - ay) * ((1 - ax) * r0[ix] + ax * r0[ix + 1]) + ay * ((1 - ax) * r1[ix] + ax * r1[ix + 1]);
}

// NCC at a pose; -2 where a care pixel falls outside the scene.
inline double ncc(const cv::Mat& scene, const Points& p, const Pose& pose) {
  const double a = pose.angle_deg * std::numbers::pi / 180.0;
  const double c = std::cos(a) * pose.scale, s = std::sin(a) * pose.scale;
  double si = 0, sii = 0, sti = 0;
  const std::size_t n = p.t.size();
  for (std::size_t k = 0; k < n; ++k) {
    const double x = pose.x + c * p.dx[k] + s * p.dy[k], y = pose.y - s * p.dx[k] + c * p.dy[k];
    if (x < 0 || y < 0 || x >= scene.cols - 1 || y >= scene.rows - 1) return -2;
    const double v = bilinear(scene, x, y);
    si += v, sii += v * v, sti += p.t[k] * v;
  }
  const double var = sii - si * si / static_cast<double>(n);
  return var > 0 && p.tt > 0 ? sti / std::sqrt(var * p.tt) : 0.0;
}

// The best grid pose within +-radius px (integer steps from the centre's nearest grid position)
// and +-steps angle steps of `near`, then the continuous maximum from it (coordinate search with
// shrinking steps in x, y, angle and, where scale_free, scale).
inline Pose best_near(const cv::Mat& scene, const Points& p, const Pose& near, int radius, int steps, double angle_step,
                      bool scale_free, double& score) {
  Pose best = near;
  score = -3;
  for (int k = -steps; k <= steps; ++k)
    for (int dy = -radius; dy <= radius; ++dy)
      for (int dx = -radius; dx <= radius; ++dx) {
        const Pose q{std::round(near.x) + dx, std::round(near.y) + dy, near.angle_deg + k * angle_step, near.scale};
        const double v = ncc(scene, p, q);
        if (v > score) score = v, best = q;
      }
  double step_px = 0.5, step_deg = 0.5 * angle_step, step_scale = 0.005;
  for (int round = 0; round < 60 && step_px > 2e-4; ++round) {
    bool moved = false;
    for (int axis = 0; axis < (scale_free ? 4 : 3); ++axis)
      for (int sign : {-1, 1}) {
        Pose q = best;
        if (axis == 0) q.x += sign * step_px;
        if (axis == 1) q.y += sign * step_px;
        if (axis == 2) q.angle_deg += sign * step_deg;
        if (axis == 3) q.scale *= 1 + sign * step_scale;
        const double v = ncc(scene, p, q);
        if (v > score) score = v, best = q, moved = true;
      }
    if (!moved) step_px *= 0.5, step_deg *= 0.5, step_scale *= 0.5;
  }
  return best;
}

inline double angle_diff(double a, double b) {
  double d = std::fmod(a - b, 360.0);
  if (d > 180) d -= 360;
  if (d < -180) d += 360;
  return std::abs(d);
}

}  // namespace reference
