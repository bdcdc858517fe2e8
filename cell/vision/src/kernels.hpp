// Internal: templates stored as row spans of care pixels, and the per-position score kernels.
// Not installed; tests include it to compare the scalar and AVX2 kernels with a reference.
#pragma once

#include <cmath>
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
  int turned_w = 0, turned_h = 0;  // the whole turned rectangle's box (box_w x box_h unless trimmed)
  double cx = 0, cy = 0;  // the template centre in box coordinates
  double angle_deg = 0, scale = 1;
  std::vector<Span> spans;
  std::vector<std::uint8_t> t, m;
  std::int64_t n = 0, st = 0, stt = 0;  // care pixels, sum T, sum T^2
  double abs_dev = 0;                    // sum |T - mean T| over care pixels
  bool full_box = false;                 // every box pixel cares (window sums from integrals)
  std::vector<std::uint8_t> row_care, row_val, pad_t, pad_m;  // construction scratch (emptied in trained models)
  std::size_t bytes() const { return spans.size() * sizeof(Span) + t.size() + m.size(); }
};

// Top-level screening form of a pose: the zero-mean template k * (T - mean T) on care pixels,
// rounded to int8 with |tap| <= kMaxScreenTap and summing to exactly 0, as quads of horizontally
// adjacent taps packed in an int32 (low byte = left pixel), for the quad-row kernel. Four taps per
// 32-bit lane let one instruction do 32 multiply-adds (u8 image x s8 taps: _mm256_maddubs_epi16,
// or _mm256_dpbusd_avx_epi32 with AVX-VNNI); int8 taps cost the screen < 0.1 % of its correlation.
struct QuadTemplate {
  std::vector<std::int32_t> taps;
  std::vector<std::int16_t> dy, dx;  // box position of each quad's left pixel
  std::int64_t care = 0;             // care pixels screened (n)
  double inv_norm = 0;               // 1 / sqrt(n * sum taps^2), 0 for a flat template
  int win_w = 0, win_h = 0;          // axis-aligned window approximating the footprint
  int win_x = 0, win_y = 0;          // its offset from the box's top-left
  std::size_t bytes() const { return taps.size() * 8; }
};
// Two products of a pixel and a tap then fit the int16 lane of _mm256_maddubs_epi16 unsaturated
// (2 * 255 * 64 < 32767), so every kernel returns the same exact sums.
constexpr int kMaxScreenTap = 64;

// Quad rows of an image: qr[y * stride + x] = I(x, y) | I(x+1, y) << 8 | I(x+2, y) << 16 |
// I(x+3, y) << 24 (0 past the right edge), then 4 rows of zeros; stride = cols + 16.
// screen computes, for output rows y0..y0+3 and x in [0, nx) (and possibly on to nx rounded up to 16),
// out[r * ostride + x] = sum over quads of taps . (I(x+dx+q, y0+r+dy), q = 0..3).
// qr must be readable 16 columns and 4 rows past every box the outputs touch.
void build_quad_rows(const cv::Mat& img8u, std::vector<std::uint32_t>& qr, std::size_t& stride);

struct Sums {
  std::int64_t ti = 0, i = 0, ii = 0;  // sum m*T*I, sum m*I, sum m*I^2
};

// A run of care pixels of one pose's box row: dx .. dx + len - 1 on row dy.
struct CareRun {
  int dy = 0, dx = 0, len = 0;
};

// One output row of the top-level screen's exact window statistics: for box top-lefts (x0 + i, y),
// i < n, the grey-level spread over a pose's care runs (`care` pixels in all), from row prefix
// sums (pre1[r * pw + x] = sum of row r's first x pixels, pre2 of their squares):
// inv[i] = care / sqrt(care * S2 - S1^2) = 1 / sd, or 0 where the variance is <= 0.25 (flat).
// The sums are exact integers and the last step is the same double arithmetic in every kernel,
// so all kernels give the same floats.
struct CareRows {
  const CareRun* runs = nullptr;
  std::size_t count = 0;
  std::int64_t care = 0;
};

// The least-squares refinement's points (refine.hpp), as arrays of n floats.
struct RefinePoints {
  const float* px = nullptr;  // offset from the template centre
  const float* py = nullptr;
  const float* t = nullptr;   // zero-mean template value
  const float* sd[4] = {};    // steepest-descent images; np of them are used
  std::size_t n = 0;
  int np = 0;
};

// Sums over the points of v = I(W(p)) - 128, I sampled bilinearly at W(p) = (w[0] px + w[1] py +
// w[2], w[3] px + w[4] py + w[5]). The caller guarantees 0 <= x < cols - 3 and 0 <= y < rows - 1
// for every point (the vector kernel reads four bytes from each of the two rows). The kernels
// accumulate in float lanes in different orders: they agree to about 1e-6 relative, not exactly.
struct RefineSums {
  double v = 0, vv = 0, vt = 0;  // sum v, sum v^2, sum v t
  double vsd[4] = {};            // sum v sd[k]
};

// img points to the image pixel under the template box's top-left corner.
struct Kernels {
  void (*sums)(const SpanTemplate&, const std::uint8_t* img, std::size_t stride, Sums& out);
  std::int64_t (*ti)(const SpanTemplate&, const std::uint8_t* img, std::size_t stride);
  std::int64_t (*sad)(const SpanTemplate&, const std::uint8_t* img, std::size_t stride);
  void (*screen)(const QuadTemplate& t, const std::uint32_t* qr, std::size_t stride, int y0, int nx,
                 std::int32_t* out, std::size_t ostride);
  // best[x] = max(best[x], num[x] * scale * inv[x]); pose[x] = p where it grew; x < n.
  void (*update_best)(const std::int32_t* num, const float* inv, float scale, int n, float* best, int* pose, int p);
  void (*care_inv_sd)(const CareRows& runs, const std::int32_t* pre1, const std::int32_t* pre2, std::size_t pw, int y,
                      int x0, int n, float* inv);
  // Pyramid rows: horizontal binomial at even columns (reflect-101), and the vertical combination.
  void (*pyr_row_h)(const std::uint8_t* src, int w, std::uint16_t* out, int dw);
  void (*pyr_row_v)(const std::uint16_t* const rows[5], int dw, std::uint8_t* out);
  void (*refine_sums)(const RefinePoints& p, const float w[6], const std::uint8_t* img, std::size_t stride,
                      RefineSums& out);
  // Resamples img into out: out(x, y) = I(w[0] x + w[1] y + w[2], w[3] x + w[4] y + w[5]),
  // bilinear, rounded to nearest, the image's border replicated (cv::warpAffine with
  // WARP_INVERSE_MAP and BORDER_REPLICATE, but in float, not OpenCV's 1/32 px steps: the two
  // differ by at most one grey level). Both kernels give the same bytes.
  void (*warp_bilinear)(const cv::Mat& img8u, const float w[6], cv::Mat& out8u);
  const char* name;
};

inline int reflect101(int i, int n) { return i < 0 ? -i : (i >= n ? 2 * n - 2 - i : i); }
// Scalar pyramid rows, also used by the AVX2 kernels for their borders.
void pyr_row_h_scalar(const std::uint8_t* src, int w, std::uint16_t* out, int dw);
void pyr_row_v_scalar(const std::uint16_t* const rows[5], int dw, std::uint8_t* out);
// Scalar warp of out's rows [y0, y1) and columns [x0, out.cols), also the AVX2 kernel's border.
void warp_bilinear_scalar_rows(const cv::Mat& img8u, const float w[6], cv::Mat& out8u, int y0, int y1, int x0);
// Scalar exact window statistics for outputs [begin, n), also the AVX2 kernel's tail.
void care_inv_sd_scalar_from(const CareRows& runs, const std::int32_t* pre1, const std::int32_t* pre2, std::size_t pw,
                             int y, int x0, int begin, int n, float* inv);
// 1 / sd from exact care sums (the shared last step of care_inv_sd).
inline float inv_sd_of(double s1, double s2, double care) {
  const double d = care * s2 - s1 * s1;  // care^2 x variance, exact in double for any top level
  return d > 0.25 * care * care ? static_cast<float>(care / std::sqrt(d)) : 0.0f;
}
// Scalar refinement sums over points [begin, n), also the AVX2 kernel's tail.
void refine_sums_scalar_from(const RefinePoints& p, std::size_t begin, const float w[6], const std::uint8_t* img,
                             std::size_t stride, RefineSums& out);

// The AVX-VNNI screen (kernels_vnni.cpp); call only where avx2_vnni_kernels() is not null.
void screen_avx2_vnni(const QuadTemplate& t, const std::uint32_t* qr, std::size_t stride, int y0, int nx,
                      std::int32_t* out, std::size_t ostride);

const Kernels& scalar_kernels();
const Kernels* avx2_kernels();       // nullptr when the CPU lacks AVX2
const Kernels* avx2_vnni_kernels();  // AVX2 with the AVX-VNNI screen; nullptr without AVX-VNNI
const Kernels& best_kernels();       // the fastest the CPU runs, chosen once at run time
// Benchmarks only: make best_kernels() return k (nullptr: back to the CPU's choice).
void override_best_kernels(const Kernels* k);

// Builds the span form of templ (CV_8UC1) with mask (CV_8UC1, 255 = care; empty = all care),
// rotated by angle_deg and scaled by scale about its centre ((w-1)/2, (h-1)/2), bilinear.
// Reuses out's storage (no allocation once its vectors have grown).
// trim: the box is the smallest holding the care pixels (cx, cy moved with it), not the whole
// turned rectangle. The search trims every pose so that it scores a pose wherever its care pixels
// lie in the image: a template taught to hold its part at any angle has a box far larger than the
// part (158 x 156 px for a 120 x 96 px bracket), and a part near the frame's edge would otherwise
// be searchable only where belt that does not count lies in the frame too. The spans are padded
// within the trimmed box as within a whole one (the vector kernels' blocks).
void make_span_template(const cv::Mat& templ, const cv::Mat& mask, double angle_deg, double scale,
                        SpanTemplate& out, bool trim = false);

// The screening form of a level's template at a pose (same box geometry as make_span_template),
// over the care pixels of every keep_every-th quad of each row (1 = all; a sparser screen costs
// less where the search window is small enough to afford fewer pixels, see match.cpp).
void make_quad_template(const SpanTemplate& pose, cv::Size level_templ_size, QuadTemplate& out,
                        int keep_every = 1);

// Gaussian pyramid step, equal to cv::pyrDown (5x5 binomial, reflect-101 border, rounded), but
// into caller-owned buffers so a warm search allocates nothing.
void pyr_down(const cv::Mat& src, cv::Mat& dst, std::vector<std::uint16_t>& scratch);

// Raw score and similarity from the kernel sums (see match.hpp for the definitions).
double raw_score(ScoreMethod method, const SpanTemplate& t, const Sums& s, std::int64_t sad);
double similarity(ScoreMethod method, const SpanTemplate& t, const Sums& s, std::int64_t sad);

}  // namespace cell::vision::detail
