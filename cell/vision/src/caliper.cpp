#include "cell/vision/caliper.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

namespace cell::vision {
namespace {

double median_of(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

}  // namespace

std::optional<double> last_part_column(const cv::Mat& gray8, const cv::Rect& window, const CaliperParams& p) {
  CV_Assert(gray8.type() == CV_8UC1);
  const cv::Rect w = window & cv::Rect(0, 0, gray8.cols, gray8.rows);
  if (w.width < 2 * p.belt_columns + 1 || w.height < p.min_rows) return std::nullopt;
  // Smoothed along each column only: noise drops, and the edge is not spread across columns.
  cv::Mat smooth;
  cv::blur(gray8(w), smooth, cv::Size(1, 3), cv::Point(-1, -1), cv::BORDER_REPLICATE);
  std::vector<double> belt;
  for (int y = 0; y < smooth.rows; ++y) {
    for (int x = smooth.cols - p.belt_columns; x < smooth.cols; ++x) belt.push_back(smooth.at<std::uint8_t>(y, x));
  }
  const double level = median_of(belt);
  for (double& b : belt) b = std::abs(b - level);
  const double step = std::max(p.min_step, p.noise_factor * 1.4826 * median_of(belt));
  auto is_part = [&](int x) {
    int rows = 0;
    for (int y = 0; y < smooth.rows && rows < p.min_rows; ++y) {
      if (std::abs(smooth.at<std::uint8_t>(y, x) - level) > step) ++rows;
    }
    return rows >= p.min_rows;
  };
  // The part's end is the last of `min_columns` part columns in a row: the belt's texture lights
  // up a column here and there, a part's edge does not stop after one.
  int run = 0;
  for (int x = smooth.cols - p.belt_columns - 1; x >= 0; --x) {
    run = is_part(x) ? run + 1 : 0;
    if (run == p.min_columns) return w.x + x + p.min_columns - 1;
  }
  return std::nullopt;
}

}  // namespace cell::vision
