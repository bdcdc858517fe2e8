#include "calibration/belt_motion.hpp"

#include <cmath>

#include <opencv2/imgproc.hpp>

namespace calibration {

std::optional<LineFit> fit_line(const std::vector<double>& x, const std::vector<double>& y) {
  const std::size_t n = x.size();
  if (n < 2 || y.size() != n) return std::nullopt;
  double mx = 0, my = 0;
  for (std::size_t i = 0; i < n; ++i) mx += x[i], my += y[i];
  mx /= static_cast<double>(n);
  my /= static_cast<double>(n);
  double sxx = 0, sxy = 0;
  for (std::size_t i = 0; i < n; ++i) sxx += (x[i] - mx) * (x[i] - mx), sxy += (x[i] - mx) * (y[i] - my);
  if (sxx <= 0.0) return std::nullopt;
  LineFit f;
  f.slope = sxy / sxx;
  f.intercept = my - f.slope * mx;
  double sq = 0;
  for (std::size_t i = 0; i < n; ++i) sq += std::pow(y[i] - (f.slope * x[i] + f.intercept), 2);
  f.rms = std::sqrt(sq / static_cast<double>(n));
  return f;
}

MotionResult fit_belt_motion(const std::vector<TrackSample>& samples) {
  MotionResult out;
  std::vector<double> t, x, count, xc;
  for (const auto& s : samples) {
    t.push_back(s.t_s);
    x.push_back(s.x_mm);
    if (s.count) count.push_back(*s.count), xc.push_back(s.x_mm);
  }
  const auto speed = fit_line(t, x);
  if (samples.size() < 3 || !speed) {
    out.error = "at least 3 tracked positions at distinct times, got " + std::to_string(samples.size());
    return out;
  }
  BeltMotion& m = out.motion;
  m.present = true;
  m.method = "tracked_part";
  m.speed_mm_per_s = std::abs(speed->slope);
  m.residual_mm = speed->rms;
  m.samples = static_cast<int>(samples.size());
  if (!count.empty()) {
    const auto enc = fit_line(count, xc);
    if (count.size() != samples.size() || !enc) {
      out.error = "an encoder count with every position (and at least two distinct), got " +
                  std::to_string(count.size()) + " of " + std::to_string(samples.size());
      m.present = false;
      return out;
    }
    m.mm_per_count = std::abs(enc->slope);
    m.residual_mm = std::max(m.residual_mm, enc->rms);
  }
  return out;
}

std::optional<cv::Point2d> find_part_centroid(const cv::Mat& gray) {
  if (gray.empty() || gray.type() != CV_8UC1) return std::nullopt;
  cv::Mat bin;
  cv::threshold(gray, bin, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
  if (cv::countNonZero(bin) * 2 > bin.rows * bin.cols) cv::bitwise_not(bin, bin);
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(bin, labels, stats, centroids, 8, CV_32S);
  int best = -1, best_area = 0;
  for (int i = 1; i < n; ++i) {
    const int x = stats.at<int>(i, cv::CC_STAT_LEFT), y = stats.at<int>(i, cv::CC_STAT_TOP);
    const int w = stats.at<int>(i, cv::CC_STAT_WIDTH), h = stats.at<int>(i, cv::CC_STAT_HEIGHT);
    const int area = stats.at<int>(i, cv::CC_STAT_AREA);
    const bool inside = x > 0 && y > 0 && x + w < gray.cols && y + h < gray.rows;
    if (inside && area > best_area) best_area = area, best = i;
  }
  if (best < 0 || best_area < 20) return std::nullopt;
  return cv::Point2d(centroids.at<double>(best, 0), centroids.at<double>(best, 1));
}

}  // namespace calibration
