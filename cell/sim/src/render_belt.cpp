// The belt surface: dark rubber with a fine grain, faint wear streaks along the belt, slow
// brightness variation and sparse dust specks and scratches. Built once, periodic in x, so the
// moving belt is a shifted read of one texture.
#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "render_detail.hpp"

namespace cell::sim {
namespace {

using detail::Rng;

constexpr double kMeanGray = 45.0;
constexpr double kGrainStd2x2 = 2.0;  // fine grain, std after 2x2 averaging
constexpr double kGrainLimit = 5.0;   // soft limit of the grain, gray levels
constexpr double kStreakStd = 0.6;    // wear streaks along x
constexpr double kStreakLimit = 1.5;
constexpr double kShadeStd = 1.2;  // slow variation over many millimetres
constexpr double kSpeckMax = 5.0;  // specks and scratches stay this close to the surface

// Gaussian blur of a field that is periodic in x (rows are not periodic).
cv::Mat blur_periodic_x(const cv::Mat& field, double sigma_x, double sigma_y) {
  const int pad = static_cast<int>(std::ceil(4.0 * sigma_x)) + 1;
  cv::Mat padded;
  cv::copyMakeBorder(field, padded, 0, 0, pad, pad, cv::BORDER_WRAP);
  cv::Mat blurred;
  cv::GaussianBlur(padded, blurred, cv::Size(0, 0), sigma_x, sigma_y, cv::BORDER_REFLECT);
  return blurred(cv::Rect(pad, 0, field.cols, field.rows));  // a view; callers only read it
}

cv::Mat normal_field(int rows, int cols, std::uint64_t seed) {
  cv::Mat f(rows, cols, CV_32FC1);
  cv::RNG rng(detail::mix64(seed) | 1ULL);
  rng.fill(f, cv::RNG::NORMAL, 0.0, 1.0);
  return f;
}

// Scales a zero-mean field to the wanted standard deviation, then limits it smoothly.
void scale_and_limit(cv::Mat& f, double measured_std, double want_std, double limit) {
  const double k = measured_std > 0 ? want_std / measured_std : 0.0;
  // y = x / sqrt(1 + (x / limit)^2): linear for small x, never beyond +-limit.
  const auto kf = static_cast<float>(k), inv_limit2 = static_cast<float>(1.0 / (limit * limit));
  for (int y = 0; y < f.rows; ++y) {
    float* r = f.ptr<float>(y);
    for (int x = 0; x < f.cols; ++x) {
      const float v = kf * r[x];
      r[x] = v / std::sqrt(1.0f + v * v * inv_limit2);
    }
  }
}

double std_after_2x2(const cv::Mat& f) {
  cv::Mat avg;
  cv::blur(f, avg, cv::Size(2, 2));
  cv::Scalar mean, sd;
  cv::meanStdDev(avg, mean, sd);
  return sd[0];
}

// Adds profile(squared distance) around a point or segment, wrapping in x.
template <class Profile>
void stamp(cv::Mat& levels, cv::Point2d a, cv::Point2d b, double reach_px, Profile profile) {
  const int period = levels.cols;
  const int x0 = static_cast<int>(std::floor(std::min(a.x, b.x) - reach_px));
  const int x1 = static_cast<int>(std::ceil(std::max(a.x, b.x) + reach_px));
  const int y0 = std::max(0, static_cast<int>(std::floor(std::min(a.y, b.y) - reach_px)));
  const int y1 =
      std::min(levels.rows - 1, static_cast<int>(std::ceil(std::max(a.y, b.y) + reach_px)));
  const cv::Point2d ab = b - a;
  const double len2 = std::max(ab.dot(ab), 1e-12);
  for (int y = y0; y <= y1; ++y) {
    float* row = levels.ptr<float>(y);
    for (int x = x0; x <= x1; ++x) {
      const cv::Point2d p(x, y);
      const double t = std::clamp((p - a).dot(ab) / len2, 0.0, 1.0);
      const cv::Point2d q = a + ab * t;
      const double d2 = (p - q).dot(p - q);
      if (d2 <= reach_px * reach_px)
        row[((x % period) + period) % period] += static_cast<float>(profile(d2));
    }
  }
}

void add_specks_and_scratches(cv::Mat& levels, double px_per_mm, std::uint64_t seed) {
  Rng rng(seed);
  const double area = static_cast<double>(levels.rows) * levels.cols;
  const int specks = static_cast<int>(area / 8000.0);
  for (int i = 0; i < specks; ++i) {
    const cv::Point2d c(rng.uniform(0, levels.cols), rng.uniform(0, levels.rows));
    const double sigma = std::max(0.5, rng.uniform(0.15, 0.5) * px_per_mm);
    const double amp = rng.uniform() < 0.8 ? rng.uniform(2.5, kSpeckMax) : -rng.uniform(2.0, 4.0);
    stamp(levels, c, c, 3.0 * sigma,
          [&](double d2) { return amp * std::exp(-d2 / (2 * sigma * sigma)); });
  }
  const int scratches = static_cast<int>(area / 50000.0);
  for (int i = 0; i < scratches; ++i) {
    const cv::Point2d a(rng.uniform(0, levels.cols), rng.uniform(0, levels.rows));
    const double len = rng.uniform(15.0, 60.0) * px_per_mm;
    const double ang = rng.uniform(-8.0, 8.0) * detail::kPi / 180.0;  // wear runs along the belt
    const cv::Point2d b = a + cv::Point2d(std::cos(ang), std::sin(ang)) * len;
    const double amp = rng.uniform(2.5, 4.0);
    constexpr double kSigma = 0.45;
    stamp(levels, a, b, 3.0 * kSigma,
          [&](double d2) { return amp * std::exp(-d2 / (2 * kSigma * kSigma)); });
  }
}

// Periodic 1-D value noise along x with about one lattice point per spacing_px, one row of it.
void periodic_noise_row(double spacing_px, std::uint64_t seed, std::vector<double>& out) {
  const int p = BeltTexture::kPeriodPx;
  const int knots = std::max(2, static_cast<int>(std::lround(p / spacing_px)));
  std::vector<double> k(static_cast<std::size_t>(knots) + 1);
  for (int i = 0; i <= knots; ++i) k[i] = detail::value_noise_1d(i, seed, knots);
  out.resize(p);
  for (int x = 0; x < p; ++x) {
    const double t = static_cast<double>(x) * knots / p;
    const int i = static_cast<int>(t);
    const double f = t - i;
    out[x] = k[i] + f * f * (3.0 - 2.0 * f) * (k[i + 1] - k[i]);
  }
}

// Wear streaks: each row brighter or darker by a small amount that drifts slowly along the belt,
// slightly smoothed across rows.
cv::Mat streak_field(int rows, double px_per_mm, std::uint64_t seed) {
  cv::Mat f(rows, BeltTexture::kPeriodPx, CV_32FC1);
  Rng rng(seed);
  std::vector<double> drift;
  for (int y = 0; y < rows; ++y) {
    const double level = rng.normal();
    periodic_noise_row(10.0 * px_per_mm, rng.next(), drift);
    float* r = f.ptr<float>(y);
    for (int x = 0; x < f.cols; ++x) r[x] = static_cast<float>(level * (0.6 + 0.4 * drift[x]));
  }
  cv::GaussianBlur(f, f, cv::Size(1, 5), 0.0, 0.8, cv::BORDER_REFLECT);
  return f;
}

// Slow brightness variation over tens of millimetres (separable, periodic in x).
cv::Mat shade_field(int rows, double px_per_mm, std::uint64_t seed) {
  const double spacing = 40.0 * px_per_mm;
  std::vector<double> fx, gx;
  periodic_noise_row(spacing, seed, fx);
  periodic_noise_row(spacing, seed ^ 0x77ULL, gx);
  cv::Mat f(rows, BeltTexture::kPeriodPx, CV_32FC1);
  for (int y = 0; y < rows; ++y) {
    const double fy = detail::value_noise_1d(y / spacing, seed ^ 0x55ULL);
    const double gy = detail::value_noise_1d(y / spacing, seed ^ 0x66ULL);
    float* r = f.ptr<float>(y);
    for (int x = 0; x < f.cols; ++x) r[x] = static_cast<float>(fx[x] + fy + 1.5 * gx[x] * gy);
  }
  return f;
}

}  // namespace

BeltTexture::BeltTexture(std::uint64_t seed, double px_per_mm, int height_px)
    : height_px_(height_px) {
  CV_Assert(height_px > 0 && px_per_mm > 0.0 && px_per_mm <= kMaxPxPerMm);
  const int p = kPeriodPx;
  cv::Mat grain = blur_periodic_x(normal_field(height_px, p, seed ^ 0x1ULL),
                                  std::max(0.6, 0.22 * px_per_mm), std::max(0.6, 0.22 * px_per_mm));
  scale_and_limit(grain, std_after_2x2(grain), kGrainStd2x2, kGrainLimit);

  cv::Mat streak = streak_field(height_px, px_per_mm, seed ^ 0x2ULL);
  cv::Scalar m, sd;
  cv::meanStdDev(streak, m, sd);
  streak -= m[0];
  scale_and_limit(streak, sd[0], kStreakStd, kStreakLimit);

  cv::Mat shade = shade_field(height_px, px_per_mm, seed ^ 0x3ULL);
  cv::meanStdDev(shade, m, sd);
  shade -= m[0];
  scale_and_limit(shade, sd[0], kShadeStd, 3.0 * kShadeStd);

  cv::Mat levels = streak;
  levels += grain;
  levels += shade;
  levels += kMeanGray;
  add_specks_and_scratches(levels, px_per_mm, detail::mix64(seed ^ 0x4ULL));
  cv::copyMakeBorder(levels, levels_, 0, 0, 0, 1, cv::BORDER_WRAP);  // column p repeats column 0
}

void BeltTexture::render_levels(double offset_px, int width_px, int rows, cv::Mat& out, int first_row) const {
  CV_Assert(width_px > 0 && rows > 0 && first_row >= 0 && first_row + rows <= height_px_ && std::isfinite(offset_px));
  out.create(rows, width_px, CV_32FC1);
  const int p = kPeriodPx;
  // Frame column x shows texture column x - offset (the belt moved offset towards +x).
  double start = std::fmod(-offset_px, static_cast<double>(p));
  if (start < 0) start += p;
  int base = static_cast<int>(std::floor(start));
  const auto frac = static_cast<float>(start - base);
  base %= p;
  for (int y = 0; y < rows; ++y) {
    const float* t = levels_.ptr<float>(first_row + y);
    float* o = out.ptr<float>(y);
    int x = 0;
    int idx = base;
    while (x < width_px) {
      const int run = std::min(width_px - x, p - idx);
      for (int k = 0; k < run; ++k) o[x + k] = t[idx + k] + frac * (t[idx + k + 1] - t[idx + k]);
      x += run;
      idx = 0;
    }
  }
}

void BeltTexture::render(double offset_px, int width_px, cv::Mat& out) const {
  cv::Mat levels;
  render_levels(offset_px, width_px, height_px_, levels);
  levels.convertTo(out, CV_8UC1);
}

}  // namespace cell::sim
