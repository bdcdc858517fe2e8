// Least-squares pose refinement (see refine.hpp).
#include "refine.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace cell::vision::detail {
namespace {

// At most this many points: 2048 well-spread strong-gradient pixels fix a pose far below a tenth
// of a pixel, and an iteration stays a few microseconds.
constexpr std::size_t kMaxPoints = 2048;
// Points are drawn from the strongest-gradient share of the care pixels.
constexpr double kStrongShare = 0.5;
// Converged when no point moves further than this in a step (px).
constexpr double kSettledPx = 1e-3;
// Points stay this far inside the template's box. A point's gradient and its bilinear sample each
// reach a pixel beyond it, so at the box's outer ring the scene's surroundings of the part leak
// into both (measured: pasted parts at 1 px from the edge, worst error 0.10 px; at 2 px, 0.007 px).
constexpr int kBorder = 2;

double deg2rad(double d) { return d * std::numbers::pi / 180.0; }

// Inverse of a symmetric positive definite n x n matrix (Gauss-Jordan with partial pivoting);
// false when it is singular.
bool invert(std::array<std::array<double, RefineModel::kMaxParams>, RefineModel::kMaxParams>& m, int n) {
  std::array<std::array<double, 2 * RefineModel::kMaxParams>, RefineModel::kMaxParams> a{};
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) a[i][j] = m[i][j], a[i][n + j] = i == j ? 1.0 : 0.0;
  for (int c = 0; c < n; ++c) {
    int p = c;
    for (int r = c + 1; r < n; ++r)
      if (std::abs(a[r][c]) > std::abs(a[p][c])) p = r;
    if (std::abs(a[p][c]) < 1e-12) return false;
    std::swap(a[p], a[c]);
    const double inv = 1.0 / a[c][c];
    for (int j = 0; j < 2 * n; ++j) a[c][j] *= inv;
    for (int r = 0; r < n; ++r) {
      if (r == c) continue;
      const double f = a[r][c];
      for (int j = 0; j < 2 * n; ++j) a[r][j] -= f * a[c][j];
    }
  }
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) m[i][j] = a[i][n + j];
  return true;
}

struct Candidate {
  int x, y;
  float g2;
};

// Care pixels kBorder or more inside the template's box, strongest gradients first, the strong
// share kept and thinned evenly (in raster order) to kMaxPoints.
std::vector<Candidate> pick_points(const cv::Mat& t, const cv::Mat& gx, const cv::Mat& gy, const cv::Mat& mask) {
  std::vector<Candidate> all;
  const int e = kBorder;
  for (int y = e; y + e < t.rows; ++y)
    for (int x = e; x + e < t.cols; ++x) {
      if (!mask.at<std::uint8_t>(y, x)) continue;
      const float a = gx.at<float>(y, x), b = gy.at<float>(y, x);
      all.push_back({x, y, a * a + b * b});
    }
  const std::size_t strong = static_cast<std::size_t>(std::ceil(kStrongShare * static_cast<double>(all.size())));
  std::nth_element(all.begin(), all.begin() + static_cast<std::ptrdiff_t>(std::min(strong, all.size())), all.end(),
                   [](const Candidate& a, const Candidate& b) { return a.g2 > b.g2; });
  all.resize(std::min(strong, all.size()));
  std::sort(all.begin(), all.end(), [](const Candidate& a, const Candidate& b) { return a.y != b.y ? a.y < b.y : a.x < b.x; });
  if (all.size() <= kMaxPoints) return all;
  std::vector<Candidate> thinned;
  thinned.reserve(kMaxPoints);
  const double stride = static_cast<double>(all.size()) / static_cast<double>(kMaxPoints);
  for (std::size_t k = 0; k < kMaxPoints; ++k) thinned.push_back(all[static_cast<std::size_t>(static_cast<double>(k) * stride)]);
  return thinned;
}

// Whether every point maps inside the image with room for the kernels' reads (see RefineSums):
// the points' bounding box mapped by the pose contains their images, so its corners decide.
bool inside(const RefineModel& rm, cv::Size image, double x0, double y0, double c, double s) {
  const double xs[2] = {rm.x_min, rm.x_max}, ys[2] = {rm.y_min, rm.y_max};
  for (double px : xs)
    for (double py : ys) {
      const double x = x0 + c * px + s * py, y = y0 - s * px + c * py;
      if (!(x >= 0 && y >= 0 && x < image.width - 3 && y < image.height - 1)) return false;
    }
  return true;
}

}  // namespace

RefineModel make_refine_model(const cv::Mat& templ8u, const cv::Mat& mask, bool with_scale) {
  RefineModel rm;
  cv::Mat t;
  templ8u.convertTo(t, CV_32F);
  cv::Mat gx(t.size(), CV_32F, cv::Scalar(0)), gy(t.size(), CV_32F, cv::Scalar(0));
  for (int y = 1; y + 1 < t.rows; ++y)
    for (int x = 1; x + 1 < t.cols; ++x) {
      gx.at<float>(y, x) = 0.5f * (t.at<float>(y, x + 1) - t.at<float>(y, x - 1));
      gy.at<float>(y, x) = 0.5f * (t.at<float>(y + 1, x) - t.at<float>(y - 1, x));
    }
  const std::vector<Candidate> pts = pick_points(t, gx, gy, mask);
  if (pts.size() < 16) return rm;
  const int np = with_scale ? 4 : 3;
  const double ctx = (t.cols - 1) / 2.0, cty = (t.rows - 1) / 2.0;
  const std::size_t n = pts.size();
  rm.px.resize(n);
  rm.py.resize(n);
  rm.t.resize(n);
  std::array<std::vector<double>, RefineModel::kMaxParams> sd;
  for (int k = 0; k < np; ++k) sd[k].resize(n);
  double mean_t = 0;
  for (const Candidate& c : pts) mean_t += t.at<float>(c.y, c.x);
  mean_t /= static_cast<double>(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Candidate& c = pts[i];
    const double x = c.x - ctx, y = c.y - cty;
    const double tx = gx.at<float>(c.y, c.x), ty = gy.at<float>(c.y, c.x);
    rm.px[i] = static_cast<float>(x);
    rm.py[i] = static_cast<float>(y);
    rm.t[i] = static_cast<float>(t.at<float>(c.y, c.x) - mean_t);
    rm.radius = std::max(rm.radius, std::hypot(x, y));
    rm.x_min = std::min(rm.x_min, x), rm.x_max = std::max(rm.x_max, x);
    rm.y_min = std::min(rm.y_min, y), rm.y_max = std::max(rm.y_max, y);
    // d W / d parameter at the identity, dotted with the template gradient. The warp turns p by
    // R(a) = [cos a, sin a; -sin a, cos a] (image y down, counter-clockwise positive), whose
    // derivative at 0 maps p to (p.y, -p.x).
    sd[0][i] = tx;
    sd[1][i] = ty;
    sd[2][i] = tx * y - ty * x;
    if (with_scale) sd[3][i] = tx * x + ty * y;
  }
  for (float v : rm.t) rm.t_norm2 += static_cast<double>(v) * v;
  if (rm.t_norm2 < 1e-6 * static_cast<double>(n)) return RefineModel{};
  // Project the steepest-descent images off the offset (constant) and gain (t) directions, so that
  // the step ignores a change of brightness or contrast.
  for (int k = 0; k < np; ++k) {
    double mean = 0, dot = 0;
    for (std::size_t i = 0; i < n; ++i) mean += sd[k][i], dot += sd[k][i] * rm.t[i];
    mean /= static_cast<double>(n);
    const double g = dot / rm.t_norm2;
    for (std::size_t i = 0; i < n; ++i) sd[k][i] -= mean + g * rm.t[i];
  }
  std::array<std::array<double, RefineModel::kMaxParams>, RefineModel::kMaxParams> h{};
  for (int a = 0; a < np; ++a)
    for (int b = 0; b < np; ++b)
      for (std::size_t i = 0; i < n; ++i) h[a][b] += sd[a][i] * sd[b][i];
  if (!invert(h, np)) return RefineModel{};
  rm.h_inv = h;
  for (int k = 0; k < np; ++k) rm.sd[k].assign(sd[k].begin(), sd[k].end());
  rm.params = np;
  return rm;
}

bool refine_pose(const RefineModel& rm, const cv::Mat& image8u, RefinePose& pose, double max_shift_px,
                 double max_turn_deg, const Kernels& kernels, int max_iterations) {
  if (rm.empty() || image8u.empty()) return false;
  CV_Assert(image8u.type() == CV_8UC1);
  const RefinePoints pts = rm.points();
  const double n = static_cast<double>(pts.n);
  RefinePose p = pose;
  double start_r = -2;
  for (int it = 0; it < max_iterations; ++it) {
    const double rad = deg2rad(p.angle_deg);
    const double c = std::cos(rad) * p.scale, s = std::sin(rad) * p.scale;
    if (!inside(rm, image8u.size(), p.x, p.y, c, s)) return false;
    const float w[6] = {static_cast<float>(c), static_cast<float>(s), static_cast<float>(p.x),
                        static_cast<float>(-s), static_cast<float>(c), static_cast<float>(p.y)};
    RefineSums sums;
    kernels.refine_sums(pts, w, image8u.data, image8u.step[0], sums);
    const double var = sums.vv - sums.v * sums.v / n;
    if (var <= 0) return false;
    const double r = sums.vt / std::sqrt(var * rm.t_norm2);
    if (it == 0) start_r = r;
    // The image's gain onto the template: the step is the template's, scaled back by it.
    const double gain = sums.vt / rm.t_norm2;
    if (gain <= 0) return false;
    std::array<double, RefineModel::kMaxParams> d{};
    for (int a = 0; a < pts.np; ++a)
      for (int k = 0; k < pts.np; ++k) d[a] += rm.h_inv[a][k] * sums.vsd[k] / gain;
    // Inverse composition: W <- W o W(d)^-1. W(d) moves p to (1 + d3) R(d2) p + (d0, d1).
    const double ds = pts.np > 3 ? d[3] : 0.0;
    p.angle_deg -= d[2] * 180.0 / std::numbers::pi;
    p.scale /= 1.0 + ds;
    const double nrad = deg2rad(p.angle_deg);
    const double nc = std::cos(nrad) * p.scale, ns = std::sin(nrad) * p.scale;
    p.x -= nc * d[0] + ns * d[1];
    p.y -= -ns * d[0] + nc * d[1];
    if (std::hypot(p.x - pose.x, p.y - pose.y) > max_shift_px ||
        std::abs(std::remainder(p.angle_deg - pose.angle_deg, 360.0)) > max_turn_deg)
      return false;
    // Settled: the last step was too small to change the correlation measured before it.
    const double moved = std::hypot(d[0], d[1]) + (std::abs(d[2]) + std::abs(ds)) * rm.radius;
    if (moved < kSettledPx) {
      if (r < start_r - 1e-4) return false;
      pose = p;
      return true;
    }
  }
  return false;
}

}  // namespace cell::vision::detail
