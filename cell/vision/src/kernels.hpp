// Internal: templates stored as row spans of care pixels, and the per-position score kernels.
// Not installed; tests include it to compare the scalar and AVX2 kernels with a reference.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "cell/vision/match.hpp"

namespace cell::vision::detail {

// One run of consecutive pixels of a template row that holds at least one care pixel.
struct Span {
  int dy = 0;   // row in the template's box
  int dx = 0;   // first column in the template's box
  int len = 0;  // pixels
  int off = 0;  // index of the first pixel in SpanTemplate::t / m
};

// A (possibly rotated and scaled) template as spans of its box. t holds the template grey value on
// care pixels and 0 elsewhere; m holds 255 on care pixels and 0 elsewhere.
struct SpanTemplate {
  int box_w = 0, box_h = 0;
  double cx = 0, cy = 0;  // the template centre in box coordinates
  double angle_deg = 0, scale = 1;
  std::vector<Span> spans;
  std::vector<std::uint8_t> t, m;
  std::int64_t n = 0, st = 0, stt = 0;  // care pixels, sum T, sum T^2
  double abs_dev = 0;                    // sum |T - mean T| over care pixels
  bool full_box = false;                 // every box pixel cares (window sums from integrals)
  std::vector<std::uint8_t> row_care, row_val;  // construction scratch (emptied in trained models)
  std::size_t bytes() const { return spans.size() * sizeof(Span) + t.size() + m.size(); }
};

// Top-level screening form of a pose: the zero-mean template 2*(T - mean T) on care pixels, as
// horizontal pairs of int16 taps packed in an int32 (low = left pixel), for the pair-row kernel.
struct PairTemplate {
  std::vector<std::int32_t> taps;
  std::vector<std::int16_t> dy, dx;  // box position of each pair's left pixel
  double inv_norm = 0;               // 1 / sqrt(n * sum taps^2), 0 for a flat template
  int win_w = 0, win_h = 0;          // axis-aligned window approximating the footprint
  int win_x = 0, win_y = 0;          // its offset from the box's top-left
  std::size_t bytes() const { return taps.size() * 8; }
};

// Pair rows of an image: pr[y * stride + x] = I(x, y) | I(x + 1, y) << 16 (0 past the right edge).
// screen computes, for output rows y0..y0+3 and x in [0, nx rounded up to 16),
// out[r * ostride + x] = sum over pairs of taps . (I(x+dx, y0+r+dy), I(x+dx+1, y0+r+dy)).
// pr must be readable 16 columns and 4 rows past every box the outputs touch.

struct Sums {
  std::int64_t ti = 0, i = 0, ii = 0;  // sum m*T*I, sum m*I, sum m*I^2
};

// img points to the image pixel under the template box's top-left corner.
struct Kernels {
  void (*sums)(const SpanTemplate&, const std::uint8_t* img, std::size_t stride, Sums& out);
  std::int64_t (*ti)(const SpanTemplate&, const std::uint8_t* img, std::size_t stride);
  std::int64_t (*sad)(const SpanTemplate&, const std::uint8_t* img, std::size_t stride);
  void (*screen)(const PairTemplate& t, const std::int32_t* pr, std::size_t stride, int y0, int nx,
                 std::int32_t* out, std::size_t ostride);
  const char* name;
};

const Kernels& scalar_kernels();
const Kernels* avx2_kernels();  // nullptr when the CPU lacks AVX2
const Kernels& best_kernels();  // chosen once at run time

// Builds the span form of templ (CV_8UC1) with mask (CV_8UC1, 255 = care; empty = all care),
// rotated by angle_deg and scaled by scale about its centre ((w-1)/2, (h-1)/2), bilinear.
// Reuses out's storage (no allocation once its vectors have grown).
void make_span_template(const cv::Mat& templ, const cv::Mat& mask, double angle_deg, double scale,
                        SpanTemplate& out);

// The screening form of a level's template at a pose (same box geometry as make_span_template).
void make_pair_template(const SpanTemplate& pose, cv::Size level_templ_size, PairTemplate& out);

// Raw score and similarity from the kernel sums (see match.hpp for the definitions).
double raw_score(ScoreMethod method, const SpanTemplate& t, const Sums& s, std::int64_t sad);
double similarity(ScoreMethod method, const SpanTemplate& t, const Sums& s, std::int64_t sad);

}  // namespace cell::vision::detail
