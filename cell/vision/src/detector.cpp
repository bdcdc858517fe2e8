#include "cell/vision/detector.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include <opencv2/imgproc.hpp>

namespace cell::vision {
namespace {

struct Run {
  int begin;
  int end;  // one past the last
};

// Runs of non-zero entries in a projection (a 1xN or Nx1 row of counts). Runs separated by fewer
// than `merge_gap` empty entries are one run: a part whose silhouette has a thin gap (a can's dark
// edge shading) is not cut in two.
std::vector<Run> nonzero_runs(const cv::Mat& projection, int merge_gap) {
  std::vector<Run> runs;
  const int n = static_cast<int>(projection.total());
  const auto* v = projection.ptr<int>();
  int start = -1;
  for (int i = 0; i <= n; ++i) {
    const bool set = i < n && v[i] > 0;
    if (set && start < 0) start = i;
    if (!set && start >= 0) {
      if (!runs.empty() && start - runs.back().end < merge_gap) {
        runs.back().end = i;
      } else {
        runs.push_back({start, i});
      }
      start = -1;
    }
  }
  return runs;
}

void split_by_projection(const cv::Mat& mask01, cv::Rect r, int depth, int max_depth, int merge_gap,
                         std::vector<cv::Rect>& out) {
  cv::Mat columns;
  cv::reduce(mask01(r), columns, 0, cv::REDUCE_SUM, CV_32S);
  const auto col_runs = nonzero_runs(columns, merge_gap);
  std::vector<cv::Rect> pieces;
  for (const Run& c : col_runs) {
    const cv::Rect band(r.x + c.begin, r.y, c.end - c.begin, r.height);
    cv::Mat rows;
    cv::reduce(mask01(band), rows, 1, cv::REDUCE_SUM, CV_32S);
    for (const Run& w : nonzero_runs(rows, merge_gap)) {
      pieces.emplace_back(band.x, band.y + w.begin, band.width, w.end - w.begin);
    }
  }
  // Stable: one piece that is already the region itself. Otherwise iterate on each piece (seed 000,
  // Fig. 4), bounded so a pathological mask cannot recurse without end.
  if ((pieces.size() == 1 && pieces[0] == r) || depth >= max_depth) {
    out.insert(out.end(), pieces.begin(), pieces.end());
    return;
  }
  for (const cv::Rect& piece : pieces) split_by_projection(mask01, piece, depth + 1, max_depth, merge_gap, out);
}

// Clears 8-connected groups smaller than `min_px`: dust and belt specks that survive the shake
// filter would otherwise bridge neighbouring parts into one projection box.
// labels, stats, centroids: scratch kept by the caller.
void drop_small_components(cv::Mat& mask01, int min_px, cv::Mat& labels, cv::Mat& stats, cv::Mat& centroids) {
  const int n = cv::connectedComponentsWithStats(mask01, labels, stats, centroids, 8, CV_32S);
  std::vector<std::uint8_t> keep(static_cast<std::size_t>(n), 1);
  bool any = false;
  for (int i = 1; i < n; ++i) {
    if (stats.at<int>(i, cv::CC_STAT_AREA) < min_px) {
      keep[static_cast<std::size_t>(i)] = 0;
      any = true;
    }
  }
  if (!any) return;
  for (int y = 0; y < mask01.rows; ++y) {
    const int* l = labels.ptr<int>(y);
    std::uint8_t* m = mask01.ptr<std::uint8_t>(y);
    for (int x = 0; x < mask01.cols; ++x) m[x] = m[x] && keep[static_cast<std::size_t>(l[x])];
  }
}

}  // namespace

int adaptive_threshold(const DetectorParams& p, int max_gray) {
  if (max_gray >= p.d_max) return p.th_max;
  if (max_gray <= p.d_min) return p.th_min;
  const double t = static_cast<double>(max_gray - p.d_min) / (p.d_max - p.d_min);
  return p.th_min + static_cast<int>(t * (p.th_max - p.th_min) + 0.5);
}

void shake_filter(const cv::Mat& mask01, cv::Mat& out01) {
  cv::Mat padded;
  detail::shake_filter(mask01, padded, out01);
}

namespace detail {

// One pass over a zero-bordered copy: a set pixel stays set with at least 2 of its 8 neighbours
// set (the same as filtering with the 3x3 ring and comparing, without two temporary images).
void shake_filter(const cv::Mat& mask01, cv::Mat& padded, cv::Mat& out01) {
  CV_Assert(mask01.type() == CV_8UC1);
  cv::copyMakeBorder(mask01, padded, 1, 1, 1, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  out01.create(mask01.size(), CV_8UC1);
  for (int y = 0; y < mask01.rows; ++y) {
    const std::uint8_t* above = padded.ptr<std::uint8_t>(y);
    const std::uint8_t* row = padded.ptr<std::uint8_t>(y + 1);
    const std::uint8_t* below = padded.ptr<std::uint8_t>(y + 2);
    std::uint8_t* out = out01.ptr<std::uint8_t>(y);
    for (int x = 0; x < mask01.cols; ++x) {
      const int neighbours = above[x] + above[x + 1] + above[x + 2] + row[x] + row[x + 2] + below[x] +
                             below[x + 1] + below[x + 2];
      out[x] = row[x + 1] != 0 && neighbours >= 2 ? 1 : 0;
    }
  }
}

// |small - reference| > threshold as 0/1, in one pass (no float copy of the frame, no difference
// image).
void difference_mask(const cv::Mat& small, const cv::Mat& reference, int threshold, cv::Mat& out01) {
  CV_Assert(small.type() == CV_8UC1 && reference.type() == CV_32FC1 && small.size() == reference.size());
  out01.create(small.size(), CV_8UC1);
  const auto th = static_cast<float>(threshold);
  for (int y = 0; y < small.rows; ++y) {
    const std::uint8_t* s = small.ptr<std::uint8_t>(y);
    const float* r = reference.ptr<float>(y);
    std::uint8_t* out = out01.ptr<std::uint8_t>(y);
    for (int x = 0; x < small.cols; ++x) out[x] = std::fabs(static_cast<float>(s[x]) - r[x]) > th ? 1 : 0;
  }
}

}  // namespace detail

std::vector<cv::Rect> projection_boxes(const cv::Mat& mask01, int max_depth, int merge_gap) {
  std::vector<cv::Rect> boxes;
  if (mask01.empty()) return boxes;
  split_by_projection(mask01, cv::Rect(0, 0, mask01.cols, mask01.rows), 0, max_depth, merge_gap, boxes);
  return boxes;
}

Detector::Detector(DetectorParams params) : params_(params) {}

void Detector::reset() {
  reference_.release();
  mask_.release();
  occupied_.release();
}

std::vector<Blob> Detector::detect(const cv::Mat& frame) {
  CV_Assert(frame.type() == CV_8UC1 && frame.cols >= 4 && frame.rows >= 4);
  // Seed 000 eq. (2): 2x2 averaging, which is also the low-pass before differencing.
  cv::resize(frame, small_, cv::Size(frame.cols / 2, frame.rows / 2), 0, 0, cv::INTER_AREA);
  if (reference_.empty() || reference_.size() != small_.size()) {
    small_.convertTo(reference_, CV_32F);
    mask_ = cv::Mat::zeros(small_.size(), CV_8UC1);
    return {};
  }
  double max_gray = 0;
  cv::minMaxLoc(small_, nullptr, &max_gray);
  last_threshold_ = adaptive_threshold(params_, static_cast<int>(max_gray));

  detail::difference_mask(small_, reference_, last_threshold_, raw_);
  if (params_.shake_filter) {
    detail::shake_filter(raw_, padded_, filtered_);
  } else {
    raw_.copyTo(filtered_);
  }
  if (params_.close_px > 0) {
    const int k = 2 * params_.close_px + 1;
    cv::morphologyEx(filtered_, mask_, cv::MORPH_CLOSE,
                     cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k, k)));
  } else {
    filtered_.copyTo(mask_);
  }
  if (params_.min_component_px > 0) drop_small_components(mask_, params_.min_component_px, labels_, stats_, centroids_);
  const std::vector<cv::Rect> boxes = projection_boxes(mask_, params_.max_projection_depth, params_.merge_gap_px);
  mark_occupied(boxes);
  update_reference(small_);

  std::vector<Blob> blobs;
  for (const cv::Rect& box : boxes) {
    if (box.area() < params_.min_area_px) continue;
    Blob b;
    b.box_px = cv::Rect(box.x * 2, box.y * 2, box.width * 2, box.height * 2);
    b.area_px = cv::countNonZero(mask_(box)) * 4;
    b.touches_edge = box.x == 0 || box.y == 0 || box.x + box.width >= mask_.cols ||
                     box.y + box.height >= mask_.rows;
    blobs.push_back(b);
  }
  return blobs;
}

void Detector::mark_occupied(const std::vector<cv::Rect>& boxes) {
  // Whole boxes, grown by two pixels, count as occupied: a part's interior can match the belt in
  // places (a can's dark print) and must not be learnt as belt, nor taken for the belt's light.
  occupied_.create(mask_.size(), CV_8UC1);
  occupied_.setTo(0);
  const cv::Rect frame(0, 0, mask_.cols, mask_.rows);
  for (const cv::Rect& b : boxes) {
    const cv::Rect grown = cv::Rect(b.x - 2, b.y - 2, b.width + 4, b.height + 4) & frame;
    occupied_(grown).setTo(1);
  }
}

float Detector::lighting_scale(const cv::Mat& small) const {
  // A lighting change scales the whole belt at once: rescale the background by the ratio of the
  // belt's brightness now to the background's, measured outside this frame's part boxes (a stale
  // occupancy would count a fast part's new position as belt). Light drifts slowly, so one frame
  // may change it by a bounded step only.
  std::size_t free_px = 0;
  double now = 0.0, before = 0.0;
  for (int y = 0; y < small.rows; ++y) {
    const std::uint8_t* s = small.ptr<std::uint8_t>(y);
    const float* r = reference_.ptr<float>(y);
    const std::uint8_t* occupied = occupied_.ptr<std::uint8_t>(y);
    for (int x = 0; x < small.cols; ++x) {
      if (occupied[x] != 0) continue;
      ++free_px;
      now += s[x];
      before += r[x];
    }
  }
  if (free_px < small.total() / 50 || before <= static_cast<double>(free_px)) return 1.0f;
  const double step = params_.max_lighting_step;
  return static_cast<float>(std::clamp(now / before, 1.0 - step, 1.0 + step));
}

void Detector::update_reference(const cv::Mat& small) {
  if (params_.reference == DifferenceReference::previous_frame) {
    small.convertTo(reference_, CV_32F);
    return;
  }
  // Where no part is, the background learns the belt at background_rate; under parts too, but
  // fifty times slower: a region wrongly flagged (a ghost) must heal, while a part passing by
  // leaves no trace. One pass: lighting, both rates.
  const float light = lighting_scale(small);
  const auto fast = static_cast<float>(params_.background_rate);
  const auto slow = static_cast<float>(params_.background_rate * 0.02);
  for (int y = 0; y < small.rows; ++y) {
    const std::uint8_t* s = small.ptr<std::uint8_t>(y);
    float* r = reference_.ptr<float>(y);
    const std::uint8_t* occupied = occupied_.ptr<std::uint8_t>(y);
    for (int x = 0; x < small.cols; ++x) {
      const float rate = occupied[x] != 0 ? slow : fast;
      r[x] = r[x] * light * (1.0f - rate) + static_cast<float>(s[x]) * rate;
    }
  }
}

}  // namespace cell::vision
