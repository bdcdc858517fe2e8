#include "cell/vision/detector.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <numeric>
#include <utility>

#include <opencv2/imgproc.hpp>

namespace cell::vision {
namespace {

// The per-pixel loops below are element-wise (or a byte maximum, which no order changes): each
// pixel's result is the same float or byte operations in the same order whatever the vector width,
// so an AVX2 build of them (chosen at load time on CPUs that have it) gives bit-identical results at
// twice the width of the SSE2 baseline. AVX2 alone: FMA, which would round a product-sum once
// instead of twice, stays off. (The lighting's float sum is a reduction: it stays SSE2, below.)
// Under ThreadSanitizer the clones' resolver, which the dynamic loader runs while it relocates the
// program (before TSan's runtime is up), is instrumented and crashes the process at start: TSan
// builds keep the SSE2 build alone.
#if defined(__SANITIZE_THREAD__)
#define CELL_ROW_KERNEL
#else
#define CELL_ROW_KERNEL [[gnu::target_clones("avx2", "default")]]
#endif

CELL_ROW_KERNEL std::uint8_t row_max(const std::uint8_t* __restrict row, int cols) {
  std::uint8_t m = 0;
  for (int x = 0; x < cols; ++x) m = std::max(m, row[x]);
  return m;
}

// One row of the shake filter from a zero-bordered copy (rows above, at and below, each cols + 2).
// Byte arithmetic (eight 0/1 neighbours fit a byte) and no aliasing: the compiler vectorises this
// loop, which it did not with int sums.
CELL_ROW_KERNEL void shake_row(const std::uint8_t* __restrict above, const std::uint8_t* __restrict row,
                               const std::uint8_t* __restrict below, std::uint8_t* __restrict out, int cols) {
  for (int x = 0; x < cols; ++x) {
    const auto neighbours = static_cast<std::uint8_t>(above[x] + above[x + 1] + above[x + 2] + row[x] + row[x + 2] +
                                                      below[x] + below[x + 1] + below[x + 2]);
    out[x] = static_cast<std::uint8_t>((row[x + 1] != 0) & (neighbours >= 2));
  }
}

CELL_ROW_KERNEL void difference_row(const std::uint8_t* __restrict s, const float* __restrict r, float th,
                                    std::uint8_t* __restrict out, int cols) {
  for (int x = 0; x < cols; ++x) out[x] = static_cast<std::uint8_t>(std::fabs(static_cast<float>(s[x]) - r[x]) > th);
}

// The background's blend of one row: `fast` where no part is, `slow` under a part's box.
CELL_ROW_KERNEL void blend_row(const std::uint8_t* __restrict s, const std::uint8_t* __restrict occupied,
                               float* __restrict r, int cols, float light, float fast, float slow) {
  for (int x = 0; x < cols; ++x) {
    const float rate = occupied[x] != 0 ? slow : fast;
    r[x] = r[x] * light * (1.0f - rate) + static_cast<float>(s[x]) * rate;
  }
}

// out[x] = the maximum (or minimum) of in[x .. x + width): one row of a square's dilation (erosion).
CELL_ROW_KERNEL void window_row(const std::uint8_t* __restrict in, std::uint8_t* __restrict out, int cols, int width,
                                bool dilate) {
  std::memcpy(out, in, static_cast<std::size_t>(cols));
  for (int k = 1; k < width; ++k) {
    if (dilate) {
      for (int x = 0; x < cols; ++x) out[x] = std::max(out[x], in[x + k]);
    } else {
      for (int x = 0; x < cols; ++x) out[x] = std::min(out[x], in[x + k]);
    }
  }
}

// acc[x] = max (or min) of acc[x] and row[x]: one more row into a column window.
CELL_ROW_KERNEL void fold_row(const std::uint8_t* __restrict row, std::uint8_t* __restrict acc, int cols, bool dilate) {
  if (dilate) {
    for (int x = 0; x < cols; ++x) acc[x] = std::max(acc[x], row[x]);
  } else {
    for (int x = 0; x < cols; ++x) acc[x] = std::min(acc[x], row[x]);
  }
}

#undef CELL_ROW_KERNEL

// Dilation (erosion) by a square of side 2 radius + 1, separably: rows, then columns. Outside the
// image counts for nothing, as OpenCV's default morphology border: 0 pads a dilation, 255 an
// erosion, and the column window is clipped to the image. Most rows of a belt's mask are empty: an
// empty row dilates to nothing, and one in an erosion's column window erodes it to nothing, so
// those rows are cleared instead of computed.
void square_window(const cv::Mat& in, int radius, bool dilate, detail::CloseScratch& s, cv::Mat& out) {
  s.row_set.resize(static_cast<std::size_t>(in.rows));
  for (int y = 0; y < in.rows; ++y) s.row_set[static_cast<std::size_t>(y)] = row_max(in.ptr<std::uint8_t>(y), in.cols) != 0;
  cv::copyMakeBorder(in, s.padded, 0, 0, radius, radius, cv::BORDER_CONSTANT, cv::Scalar(dilate ? 0 : 255));
  s.rows.create(in.size(), CV_8UC1);
  out.create(in.size(), CV_8UC1);
  const auto cols = static_cast<std::size_t>(in.cols);
  for (int y = 0; y < in.rows; ++y) {
    if (s.row_set[static_cast<std::size_t>(y)]) {
      window_row(s.padded.ptr<std::uint8_t>(y), s.rows.ptr<std::uint8_t>(y), in.cols, 2 * radius + 1, dilate);
    } else {
      std::memset(s.rows.ptr<std::uint8_t>(y), 0, cols);
    }
  }
  for (int y = 0; y < in.rows; ++y) {
    const int first = std::max(0, y - radius), last = std::min(in.rows - 1, y + radius);
    const auto set_begin = s.row_set.begin() + first, set_end = s.row_set.begin() + last + 1;
    std::uint8_t* acc = out.ptr<std::uint8_t>(y);
    if (dilate ? std::none_of(set_begin, set_end, [](bool b) { return b; })
               : !std::all_of(set_begin, set_end, [](bool b) { return b; })) {
      std::memset(acc, 0, cols);
      continue;
    }
    std::memcpy(acc, s.rows.ptr<std::uint8_t>(first), cols);
    for (int r = first + 1; r <= last; ++r) fold_row(s.rows.ptr<std::uint8_t>(r), acc, in.cols, dilate);
  }
}

struct Run {
  int begin;
  int end;  // one past the last
};

// Runs of set entries in a projection (one flag per column or row). Runs separated by fewer than
// `merge_gap` empty entries are one run: a part whose silhouette has a thin gap (a can's dark edge
// shading) is not cut in two.
std::vector<Run> nonzero_runs(const std::vector<std::uint8_t>& projection, int merge_gap) {
  std::vector<Run> runs;
  const int n = static_cast<int>(projection.size());
  int start = -1;
  for (int i = 0; i <= n; ++i) {
    const bool set = i < n && projection[static_cast<std::size_t>(i)] != 0;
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

// The projections the runs need: whether a column (a row) of the region has a set pixel, as byte
// maxima in the vectorised row kernels (cv::reduce summed ints into a new image each call).
std::vector<std::uint8_t> column_projection(const cv::Mat& mask, cv::Rect r) {
  std::vector<std::uint8_t> set(static_cast<std::size_t>(r.width), 0);
  std::uint8_t* __restrict any = set.data();
  for (int y = r.y; y < r.y + r.height; ++y) {
    const std::uint8_t* __restrict row = mask.ptr<std::uint8_t>(y) + r.x;
    for (int x = 0; x < r.width; ++x) any[x] |= row[x];  // inline: a band's rows are short (see any_set)
  }
  return set;
}

// Whether any of n bytes is set, eight at a time: a band's rows are short, and the recursion asks
// for many of them, where a vectorised kernel's set-up and dispatch would cost more than the scan.
bool any_set(const std::uint8_t* p, int n) {
  int x = 0;
  for (std::uint64_t word = 0; x + 8 <= n; x += 8) {
    std::memcpy(&word, p + x, sizeof word);
    if (word != 0) return true;
  }
  for (; x < n; ++x)
    if (p[x] != 0) return true;
  return false;
}

std::vector<std::uint8_t> row_projection(const cv::Mat& mask, cv::Rect r) {
  std::vector<std::uint8_t> set(static_cast<std::size_t>(r.height));
  for (int y = r.y; y < r.y + r.height; ++y) set[static_cast<std::size_t>(y - r.y)] = any_set(mask.ptr<std::uint8_t>(y) + r.x, r.width);
  return set;
}

void split_by_projection(const cv::Mat& mask01, cv::Rect r, int depth, int max_depth, int merge_gap,
                         std::vector<cv::Rect>& out) {
  const auto col_runs = nonzero_runs(column_projection(mask01, r), merge_gap);
  std::vector<cv::Rect> pieces;
  for (const Run& c : col_runs) {
    const cv::Rect band(r.x + c.begin, r.y, c.end - c.begin, r.height);
    for (const Run& w : nonzero_runs(row_projection(mask01, band), merge_gap)) {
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
  for (int y = 0; y < mask01.rows; ++y)
    shake_row(padded.ptr<std::uint8_t>(y), padded.ptr<std::uint8_t>(y + 1), padded.ptr<std::uint8_t>(y + 2),
              out01.ptr<std::uint8_t>(y), mask01.cols);
}

// |small - reference| > threshold as 0/1, in one pass (no float copy of the frame, no difference
// image).
void difference_mask(const cv::Mat& small, const cv::Mat& reference, int threshold, cv::Mat& out01) {
  CV_Assert(small.type() == CV_8UC1 && reference.type() == CV_32FC1 && small.size() == reference.size());
  out01.create(small.size(), CV_8UC1);
  for (int y = 0; y < small.rows; ++y)
    difference_row(small.ptr<std::uint8_t>(y), reference.ptr<float>(y), static_cast<float>(threshold),
                   out01.ptr<std::uint8_t>(y), small.cols);
}

// cv::morphologyEx(MORPH_CLOSE) with a square, which builds a filter engine and its buffers on each
// call, a tenth of the detector's time on a mostly empty mask.
void close_square(const cv::Mat& mask01, int radius, CloseScratch& s, cv::Mat& out01) {
  CV_Assert(mask01.type() == CV_8UC1 && radius >= 0 && &mask01 != &out01);
  square_window(mask01, radius, true, s, s.dilated);
  square_window(s.dilated, radius, false, s, out01);
}

namespace {

// Appends the runs of non-zero bytes in one row, skipping zero bytes eight at a time.
void append_row_runs(const std::uint8_t* row, int cols, std::vector<MaskRun>& runs) {
  int x = 0;
  while (x < cols) {
    for (std::uint64_t word = 0; x + 8 <= cols; x += 8) {
      std::memcpy(&word, row + x, sizeof word);
      if (word != 0) break;
    }
    while (x < cols && row[x] == 0) ++x;
    if (x == cols) return;
    const int begin = x;
    while (x < cols && row[x] != 0) ++x;
    runs.push_back({begin, x});
  }
}

int root_of(std::vector<int>& parent, int i) {
  while (parent[static_cast<std::size_t>(i)] != i) {
    const int up = parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(i)])];
    parent[static_cast<std::size_t>(i)] = up;  // path halving
    i = up;
  }
  return i;
}

void unite(std::vector<int>& parent, int a, int b) {
  const int ra = root_of(parent, a), rb = root_of(parent, b);
  if (ra != rb) parent[static_cast<std::size_t>(std::max(ra, rb))] = std::min(ra, rb);
}

}  // namespace

void drop_small_components(cv::Mat& mask01, int min_px, ComponentScratch& s) {
  CV_Assert(mask01.type() == CV_8UC1);
  s.runs.clear();
  s.row_start.assign(static_cast<std::size_t>(mask01.rows) + 1, 0);
  for (int y = 0; y < mask01.rows; ++y) {
    s.row_start[static_cast<std::size_t>(y)] = static_cast<int>(s.runs.size());
    append_row_runs(mask01.ptr<std::uint8_t>(y), mask01.cols, s.runs);
  }
  s.row_start.back() = static_cast<int>(s.runs.size());
  s.parent.resize(s.runs.size());
  std::iota(s.parent.begin(), s.parent.end(), 0);
  // 8-connected: a run touches a run of the row above that overlaps it or meets it at a corner.
  for (int y = 1; y < mask01.rows; ++y) {
    int above = s.row_start[static_cast<std::size_t>(y) - 1];
    const int above_end = s.row_start[static_cast<std::size_t>(y)];
    for (int r = above_end; r < s.row_start[static_cast<std::size_t>(y) + 1]; ++r) {
      const MaskRun& run = s.runs[static_cast<std::size_t>(r)];
      while (above < above_end && s.runs[static_cast<std::size_t>(above)].end < run.begin) ++above;
      for (int q = above; q < above_end && s.runs[static_cast<std::size_t>(q)].begin <= run.end; ++q) unite(s.parent, q, r);
    }
  }
  s.area_px.assign(s.runs.size(), 0);
  for (std::size_t r = 0; r < s.runs.size(); ++r)
    s.area_px[static_cast<std::size_t>(root_of(s.parent, static_cast<int>(r)))] += s.runs[r].end - s.runs[r].begin;
  for (int y = 0; y < mask01.rows; ++y) {
    std::uint8_t* row = mask01.ptr<std::uint8_t>(y);
    for (int r = s.row_start[static_cast<std::size_t>(y)]; r < s.row_start[static_cast<std::size_t>(y) + 1]; ++r) {
      const MaskRun& run = s.runs[static_cast<std::size_t>(r)];
      if (s.area_px[static_cast<std::size_t>(root_of(s.parent, r))] < min_px)
        std::memset(row + run.begin, 0, static_cast<std::size_t>(run.end - run.begin));
    }
  }
}

}  // namespace detail

std::vector<cv::Rect> projection_boxes(const cv::Mat& mask01, int max_depth, int merge_gap) {
  std::vector<cv::Rect> boxes;
  if (mask01.empty()) return boxes;
  CV_Assert(mask01.type() == CV_8UC1);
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
  if (std::exchange(relight_, false) && !occupied_.empty()) reference_ *= lighting_scale(small_, false);
  const std::vector<cv::Rect> boxes = boxes_against(reference_);
  mark_occupied(boxes);
  update_reference(small_);
  return blobs_of(boxes);
}

std::vector<Blob> Detector::detect_against_belt_level(const cv::Mat& frame) {
  CV_Assert(frame.type() == CV_8UC1 && frame.cols >= 4 && frame.rows >= 4);
  cv::resize(frame, small_, cv::Size(frame.cols / 2, frame.rows / 2), 0, 0, cv::INTER_AREA);
  // The median: the belt covers most of any view, so parts and their shadows do not move it.
  int histogram[256] = {};
  for (int y = 0; y < small_.rows; ++y) {
    const std::uint8_t* row = small_.ptr<std::uint8_t>(y);
    for (int x = 0; x < small_.cols; ++x) ++histogram[row[x]];
  }
  const long half = static_cast<long>(small_.total()) / 2;
  long below = 0;
  int level = 0;
  while (level < 255 && (below += histogram[level]) <= half) ++level;
  level_reference_.create(small_.size(), CV_32F);
  level_reference_.setTo(cv::Scalar(level));
  return blobs_of(boxes_against(level_reference_));
}

// The seed's pipeline on the down-sampled frame: difference, shake filter, closing, dust, boxes.
std::vector<cv::Rect> Detector::boxes_against(const cv::Mat& reference) {
  // OpenCV's minMaxLoc also finds the minimum and both locations, scalar: a fifth of this.
  int max_gray = 0;
  for (int y = 0; y < small_.rows; ++y) max_gray = std::max(max_gray, static_cast<int>(row_max(small_.ptr<std::uint8_t>(y), small_.cols)));
  last_threshold_ = adaptive_threshold(params_, max_gray);
  detail::difference_mask(small_, reference, last_threshold_, raw_);
  if (params_.shake_filter) {
    detail::shake_filter(raw_, padded_, filtered_);
  } else {
    raw_.copyTo(filtered_);
  }
  if (params_.close_px > 0) {
    detail::close_square(filtered_, params_.close_px, close_, mask_);
  } else {
    filtered_.copyTo(mask_);
  }
  if (params_.min_component_px > 0) detail::drop_small_components(mask_, params_.min_component_px, components_);
  return projection_boxes(mask_, params_.max_projection_depth, params_.merge_gap_px);
}

std::vector<Blob> Detector::blobs_of(const std::vector<cv::Rect>& boxes) const {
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

float Detector::lighting_scale(const cv::Mat& small, bool bounded) const {
  // A lighting change scales the whole belt at once: rescale the background by the ratio of the
  // belt's brightness now to the background's, measured outside this frame's part boxes (a stale
  // occupancy would count a fast part's new position as belt). Light drifts slowly, so one frame
  // may change it by a bounded step only.
  // Branch-free float sums per row that the compiler may reorder (OpenMP's simd reduction,
  // compiled with -fopenmp-simd: no runtime): vectorised, where a double sum in pixel order is
  // not. All three sums are float: with integer counts beside a float sum GCC 12 left the loop
  // scalar (a third of the detector's time). The counts stay exact: a row's pixel count and its
  // gray sum (at most 255 x cols) are integers below 2^24 as long as cols <= 65535, which the
  // assert holds (255 x 65535 = 16 711 425 < 16 777 216).
  const int cols = small.cols;
  CV_Assert(cols <= 65535);
  double free_px = 0.0, now = 0.0, before = 0.0;
  for (int y = 0; y < small.rows; ++y) {
    const std::uint8_t* __restrict s = small.ptr<std::uint8_t>(y);
    const float* __restrict r = reference_.ptr<float>(y);
    const std::uint8_t* __restrict occupied = occupied_.ptr<std::uint8_t>(y);
    float free_row = 0.0f, now_row = 0.0f, before_row = 0.0f;
#pragma omp simd reduction(+ : free_row, now_row, before_row)
    for (int x = 0; x < cols; ++x) {
      const float belt = occupied[x] == 0 ? 1.0f : 0.0f;  // products, not branches
      free_row += belt;
      now_row += belt * static_cast<float>(s[x]);
      before_row += belt * r[x];
    }
    free_px += free_row;
    now += now_row;
    before += before_row;
  }
  if (free_px < static_cast<double>(small.total() / 50) || before <= free_px) return 1.0f;
  if (!bounded) return static_cast<float>(now / before);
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
  for (int y = 0; y < small.rows; ++y)
    blend_row(small.ptr<std::uint8_t>(y), occupied_.ptr<std::uint8_t>(y), reference_.ptr<float>(y), small.cols, light,
              fast, slow);
}

}  // namespace cell::vision
