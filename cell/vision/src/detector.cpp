#include "cell/vision/detector.hpp"

#include <algorithm>

#include <opencv2/imgproc.hpp>

namespace cell::vision {
namespace {

struct Run {
  int begin;
  int end;  // one past the last
};

// Runs of non-zero entries in a projection (a 1xN or Nx1 row of counts).
std::vector<Run> nonzero_runs(const cv::Mat& projection) {
  std::vector<Run> runs;
  const int n = static_cast<int>(projection.total());
  const auto* v = projection.ptr<int>();
  int start = -1;
  for (int i = 0; i <= n; ++i) {
    const bool set = i < n && v[i] > 0;
    if (set && start < 0) start = i;
    if (!set && start >= 0) {
      runs.push_back({start, i});
      start = -1;
    }
  }
  return runs;
}

void split_by_projection(const cv::Mat& mask01, cv::Rect r, int depth, int max_depth,
                         std::vector<cv::Rect>& out) {
  cv::Mat columns;
  cv::reduce(mask01(r), columns, 0, cv::REDUCE_SUM, CV_32S);
  const auto col_runs = nonzero_runs(columns);
  std::vector<cv::Rect> pieces;
  for (const Run& c : col_runs) {
    const cv::Rect band(r.x + c.begin, r.y, c.end - c.begin, r.height);
    cv::Mat rows;
    cv::reduce(mask01(band), rows, 1, cv::REDUCE_SUM, CV_32S);
    for (const Run& w : nonzero_runs(rows)) {
      pieces.emplace_back(band.x, band.y + w.begin, band.width, w.end - w.begin);
    }
  }
  // Stable: one piece that is already the region itself. Otherwise iterate on each piece (seed 000,
  // Fig. 4), bounded so a pathological mask cannot recurse without end.
  if ((pieces.size() == 1 && pieces[0] == r) || depth >= max_depth) {
    out.insert(out.end(), pieces.begin(), pieces.end());
    return;
  }
  for (const cv::Rect& piece : pieces) split_by_projection(mask01, piece, depth + 1, max_depth, out);
}

}  // namespace

int adaptive_threshold(const DetectorParams& p, int max_gray) {
  if (max_gray >= p.d_max) return p.th_max;
  if (max_gray <= p.d_min) return p.th_min;
  const double t = static_cast<double>(max_gray - p.d_min) / (p.d_max - p.d_min);
  return p.th_min + static_cast<int>(t * (p.th_max - p.th_min) + 0.5);
}

void shake_filter(const cv::Mat& mask01, cv::Mat& out01) {
  CV_Assert(mask01.type() == CV_8UC1);
  cv::Mat neighbours;
  const cv::Mat ring = (cv::Mat_<float>(3, 3) << 1, 1, 1, 1, 0, 1, 1, 1, 1);
  cv::filter2D(mask01, neighbours, CV_8U, ring, cv::Point(-1, -1), 0, cv::BORDER_CONSTANT);
  out01 = mask01 & (neighbours >= 2) / 255;
}

std::vector<cv::Rect> projection_boxes(const cv::Mat& mask01, int max_depth) {
  std::vector<cv::Rect> boxes;
  if (mask01.empty()) return boxes;
  split_by_projection(mask01, cv::Rect(0, 0, mask01.cols, mask01.rows), 0, max_depth, boxes);
  return boxes;
}

Detector::Detector(DetectorParams params) : params_(params) {}

void Detector::reset() {
  reference_.release();
  mask_.release();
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

  cv::Mat small_f;
  small_.convertTo(small_f, CV_32F);
  cv::absdiff(small_f, reference_, diff_);
  cv::Mat raw = diff_ > last_threshold_;
  raw /= 255;
  if (params_.shake_filter) {
    shake_filter(raw, filtered_);
  } else {
    filtered_ = raw;
  }
  if (params_.close_px > 0) {
    const int k = 2 * params_.close_px + 1;
    cv::morphologyEx(filtered_, mask_, cv::MORPH_CLOSE,
                     cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k, k)));
  } else {
    mask_ = filtered_.clone();
  }
  update_reference(small_f, mask_);

  std::vector<Blob> blobs;
  for (const cv::Rect& box : projection_boxes(mask_, params_.max_projection_depth)) {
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

void Detector::update_reference(const cv::Mat& small_f, const cv::Mat& mask01) {
  if (params_.reference == DifferenceReference::previous_frame) {
    small_f.copyTo(reference_);
    return;
  }
  // Learn the belt only where no part is (and a margin around parts, whose soft edges would
  // otherwise bleed into the background).
  cv::Mat busy;
  cv::dilate(mask01, busy, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(5, 5)));
  cv::Mat free_belt = busy == 0;
  cv::Mat blended;
  cv::addWeighted(reference_, 1.0 - params_.background_rate, small_f, params_.background_rate, 0.0,
                  blended);
  blended.copyTo(reference_, free_belt);
}

}  // namespace cell::vision
