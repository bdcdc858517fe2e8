// Template matching: trained pyramid model, coarse-to-fine rotation/scale search, score maps.
//
// Search outline (see match.hpp for the scores):
//   1. Top pyramid level: every pose (angle x scale on that level's grid, angle step atan(2/size))
//      is screened at every position (int8 quad kernels; a sparse screen where chance allows,
//      see kMaxScanNoise); the best pose per centre pixel forms a map whose local maxima above a
//      relaxed threshold (min_score * 0.9^level) are the candidates; each of the first places is
//      also proposed at its other angles that score locally best there (a nearly symmetric part's
//      other phases, see kMinAlternateSteps), so candidates are poses, not places.
//   2. Each candidate is refined level by level, depth first: its centre doubles, the three
//      nearest poses of the finer grid are scored around it with a hill climb, and it is dropped
//      when it falls below that level's threshold - min_score relaxed, or, once max_matches
//      matches are found, the weakest of them relaxed (the "bar").
//   3. At full resolution the peak is fitted by parabolas in x, y (per pose) and in angle/scale
//      (over the per-pose peaks); matches are then suppressed by rotated-box overlap.
//   4. Each match kept is aligned by least squares from that fit (refine.hpp).
// Every pose is scored over the box of its care pixels (make_span_template's trim), so a part is searchable
// wherever those lie in the image though the template's turned box reaches out of it; a pose with
// a care pixel outside the image is never scored (a part the frame's edge cuts is not found there).
#include <algorithm>
#include <array>
#include <cmath>
#include <deque>
#include <limits>
#include <numbers>
#include <optional>
#include <stdexcept>
#include <iomanip>
#include <sstream>
#include <string>

#include <opencv2/imgproc.hpp>

#include "cell/vision/match.hpp"
#include "kernels.hpp"
#include "refine.hpp"

namespace cell::vision {
namespace detail {


struct Level {
  cv::Mat templ, mask;  // this level's template and binary care mask
  double ctx = 0, cty = 0;
  int size = 0;  // max(w, h)
  double angle0 = 0, angle_step = 0;
  bool full_turn = false;
  std::vector<double> angles, scales;
  std::vector<SpanTemplate> poses;  // index = angle_index * scales.size() + scale_index
  // Top level only: the screening form of each pose, [d][pose] over every (1 << d)-th
  // quad (d < kScreenDensities), and the mean care pixels a pose screens at each d.
  std::vector<std::vector<QuadTemplate>> screens;
  std::vector<double> screen_care;
  bool angle_blind = false;           // top level only: see kTopAngleBlindNcc
  // Top level only: the screen's window statistics summed over each pose's care pixels exactly
  // (care_runs), not over the axis-aligned box around them (see kMinWindowFidelity).
  bool exact_windows = false;
  double window_fidelity = 1;  // care pixels' grey-level spread over the box's, on the template
  std::vector<std::vector<CareRun>> care_runs;  // [pose], with exact_windows only
  int max_box = 0;                  // largest pose box side
};

// Every care pixel of the full-resolution template, for the correlation at a match's continuous
// pose (care_ncc_at) through the refinement's bilinear kernel.
struct CarePoints {
  std::vector<float> px, py;  // offset from the template centre, template px
  std::vector<float> t;       // template value, zero mean over the care pixels
  double t_norm2 = 0;         // sum t^2
  float x_min = 0, x_max = 0, y_min = 0, y_max = 0;  // the points' bounding box
  RefinePoints points() const {
    RefinePoints p;
    p.px = px.data(), p.py = py.data(), p.t = t.data();
    p.n = px.size();
    return p;
  }
  std::size_t bytes() const { return 3 * px.size() * sizeof(float); }
};

struct ModelData {
  ModelParams params;
  std::string description;  // the levels and the search's safety choices, in words
  // What the search scores with: the method, or NCC for light-normalised L1/L2 (see match.hpp).
  ScoreMethod search_method = ScoreMethod::ncc;
  cv::Mat templ, mask;
  std::vector<Level> levels;  // [0] = full resolution
  RefineModel refine;         // the final least-squares step's points (see refine.hpp)
  CarePoints care;            // every care pixel, for care_ncc_at
  std::size_t bytes = 0;
};

struct Candidate {
  double x = 0, y = 0;  // centre, level coordinates
  double angle = 0, scale = 1, score = 0;
  double peak = 0;  // the score's peak fitted over position and angle (refine_level)
};

struct PosePeak {
  int pose = -1;
  int bx = 0, by = 0;        // box top-left of the best integer position
  double score = -2;         // best integer-position score
  double peak = -2;          // parabola peak value
  double sx = 0, sy = 0;     // subpixel offset of the peak
  bool valid() const { return pose >= 0 && score > -2; }
};

struct WindowStats {
  int w = 0, h = 0, cols = 0;
  std::vector<float> inv_sd;  // at window top-left (x, y): 1 / grey-level sd, 0 when flat
};

struct SearchScratch {
  std::vector<cv::Mat> pyr;
  std::vector<std::uint16_t> pyr_rows;
  std::vector<std::int64_t> integ, integ2;  // top level window sums
  int integ_w = 0;
  std::vector<std::uint32_t> quad_rows;  // top level quad rows
  std::vector<std::int32_t> num;         // screening numerators
  std::deque<WindowStats> windows;  // 1 / window sd per window shape (deque: stable references)
  std::vector<std::int32_t> pre1, pre2;  // exact windows: row prefix sums of I and I^2
  std::vector<float> inv_row;            // exact windows: one output row's 1 / sd
  std::size_t windows_used = 0;
  cv::Mat best, best_pose;
  std::vector<Candidate> top;
  std::vector<double> angle_scores;  // one top place's score per angle (add_alternate_angles)
  std::vector<Match> found, kept;
  // The score a candidate must still be able to beat: min_score until max_matches distinct matches
  // are found, then the weakest of them (see raise_bar).
  double bar = 0;
  std::vector<PosePeak> peaks;
  // Candidates' poses after each level below the top ([level] of (x, y, angle, scale)): one that
  // arrives where another already did would repeat its refinement step for step.
  std::vector<std::vector<std::array<double, 4>>> reached;
  SearchStats stats;
  SearchParams params;
  const Kernels* k = nullptr;
};

}  // namespace detail

namespace {

using detail::Candidate;
using detail::CarePoints;
using detail::CareRun;
using detail::Level;
using detail::ModelData;
using detail::QuadTemplate;
using detail::RefineModel;
using detail::RefinePose;
using detail::RefineSums;
using detail::PosePeak;
using detail::WindowStats;
using detail::SearchScratch;
using detail::SpanTemplate;
using detail::Sums;

constexpr double kRelaxPerLevel = 0.9;
constexpr int kTopTexturedSide = 16;
// The top-level scan may screen a sparse subset of each pose's pixels (every 2nd or 4th quad of
// a row: half or a quarter of the cost) when that still tells the part from chance: the largest
// correlation chance gives over the scan's P positions x A poses with N screened pixels is about
// sqrt(2 ln(P A) / N), and must stay below kMaxScanNoise, well under the ~0.7 a true match
// scores at the top. (128 px template, 16 px top: a whole 640x480 frame 0.31 with every pixel,
// 0.43 with half; 1280x1024 0.33 / 0.46. A 100 px part in its inspection window, 25 px top:
// 0.26 / 0.37 / 0.53.) An 8 px top over 640x480, 0.57, misses parts.
constexpr double kMaxScanNoise = 0.45;
constexpr int kScreenDensities = 3;
// The top level's screen divides by the grey-level spread of an axis-aligned window (integral
// images) unless the care pixels fill less than kMinBoxCareShare of the box (a ring, a part whose
// outline teach made don't-care): then the scene inside and around the part, not the part,
// decides the window's spread, and it is summed over the care pixels themselves (row prefix
// sums, several times slower). A disc in its square box (0.79) keeps the fast window: where the
// window misjudges a pose, the exact rescoring of the top maxima (scan_top) still ranks them.
constexpr double kMinBoxCareShare = 0.5;
// A top level is trusted when chance, over a whole frame of this size, correlates with its worst
// pose's independent pixels (see unsafe_top) no higher than kMaxTopChance; else a level less.
const cv::Size kReferenceFrame(640, 480);
constexpr double kMaxTopChance = 0.6;
// The independent share counted at least: a smooth template still meets a textured belt or a
// photograph pixel by pixel (the scene decides how smooth chance is); below this share the top is
// judged by its care pixels as if they were independent.
constexpr double kMinIndependentShare = 1.0;
constexpr double kMaxFullResStepDeg = 1.0;
// A top level whose template still correlates above this with itself turned by two angle steps is
// angle-blind (a gear whose teeth blur away looks round there): its best angle is noise, so each
// top candidate is refined from seeds spread over the range, kSeedSpacingSteps top steps apart
// (the next level's climb reaches about two top steps either way).
constexpr double kTopAngleBlindNcc = 0.9;
constexpr double kSeedSpacingSteps = 3.0;
// Top-level maxima closer than this (top-level px) are one candidate. Kept small: on a weakly
// textured part the highest top-level maximum can sit a pixel or two off while the true one
// next to it is lower; both are refined and the final overlap test merges them.
constexpr double kTopDuplicateRadius = 2.5;
constexpr double kTopScoreSpread = 0.15;
// A place's best angle at the top is not always the part's: a nearly symmetric part (a gear whose
// shading alone tells its teeth apart, a slab the wrong way round) scores its other phases within
// noise of the true one there, and refinement from the wrong phase climbs to a lesser peak a tooth
// away. So each of the first top places is also proposed at every other angle that is a local
// maximum of its score over angle within kTopScoreSpread of that place's best, keeping poses
// (place + angle), not places: suppression happens once at full resolution.
constexpr int kMinAlternateSteps = 2;  // angles closer than this (top steps) are the same phase
constexpr std::size_t kMaxTopCandidates = 400;
// On a level below the top, a match's pose nearest to the predicted angle (up to half a step of
// that level plus half a top step away) still scores over half of its peak there.
constexpr double kAbandonShare = 0.5;

double deg2rad(double d) { return d * std::numbers::pi / 180.0; }

double normalize_angle(double a) {
  a = std::fmod(a, 360.0);
  if (a <= -180.0) a += 360.0;
  if (a > 180.0) a -= 360.0;
  return a;
}

cv::Mat binary_mask(const cv::Mat& mask, cv::Size size) {
  if (mask.empty()) return cv::Mat(size, CV_8UC1, cv::Scalar(255));
  cv::Mat b;
  cv::compare(mask, 0, b, cv::CMP_NE);
  return b;
}

double care_stddev(const cv::Mat& t, const cv::Mat& m) {
  cv::Scalar mean, sd;
  cv::meanStdDev(t, mean, sd, m);
  return sd[0];
}

// Similarity of a level's template with itself turned by angle_deg about its centre (NCC over the
// turned template's care pixels; the unturned one is padded by replication to cover the box).
double self_similarity(const cv::Mat& t, const cv::Mat& m, double angle_deg) {
  SpanTemplate st;
  detail::make_span_template(t, m, angle_deg, 1.0, st);
  const double ctx = (t.cols - 1) / 2.0, cty = (t.rows - 1) / 2.0;
  const int ox = static_cast<int>(std::lround(st.cx - ctx)), oy = static_cast<int>(std::lround(st.cy - cty));
  const int pad = std::max({ox, oy, st.box_w, st.box_h}) + 1;
  cv::Mat padded;
  cv::copyMakeBorder(t, padded, pad, pad, pad, pad, cv::BORDER_REPLICATE);
  const std::uint8_t* p = padded.ptr<std::uint8_t>(pad - oy) + (pad - ox);
  Sums sums;
  detail::scalar_kernels().sums(st, p, padded.step[0], sums);
  return detail::similarity(ScoreMethod::ncc, st, sums, 0);
}

double angle_step_deg(int size) { return std::atan(2.0 / size) * 180.0 / std::numbers::pi; }

// Levels above full resolution: halve while the top keeps >= 16 px on its short side and the
// template keeps its texture (a quarter of its full-resolution contrast, at least 2 grey levels).
int auto_levels(const cv::Mat& templ, const cv::Mat& mask) {
  const double sd0 = care_stddev(templ, mask);
  cv::Mat t = templ, m = mask;
  int levels = 0;
  while (std::min((t.cols + 1) / 2, (t.rows + 1) / 2) >= kTopTexturedSide) {
    cv::Mat t2, m2;
    cv::pyrDown(t, t2);
    cv::pyrDown(m, m2);
    cv::compare(m2, 250, m2, cv::CMP_GE);
    if (cv::countNonZero(m2) < 64 || care_stddev(t2, m2) < std::max(2.0, 0.25 * sd0)) break;
    t = t2;
    m = m2;
    ++levels;
  }
  return levels;
}

void build_pose_grid(Level& lv, const ModelParams& p, bool full_resolution) {
  double step = angle_step_deg(lv.size);
  if (full_resolution) step = std::min(step, kMaxFullResStepDeg);
  const double range = p.angle_max_deg - p.angle_min_deg;
  lv.angles.clear();
  lv.full_turn = range >= 360.0 - 1e-9;
  lv.angle0 = p.angle_min_deg;
  if (lv.full_turn) {
    const int n = static_cast<int>(std::ceil(360.0 / step));
    lv.angle_step = 360.0 / n;
    for (int k = 0; k < n; ++k) lv.angles.push_back(p.angle_min_deg + k * lv.angle_step);
  } else if (range <= 0) {
    lv.angle_step = step;
    lv.angles.push_back(p.angle_min_deg);
  } else {
    const int n = static_cast<int>(std::ceil(range / step)) + 1;
    lv.angle_step = range / (n - 1);
    for (int k = 0; k < n; ++k) lv.angles.push_back(p.angle_min_deg + k * lv.angle_step);
  }
  lv.scales.clear();
  if (p.scale_max > p.scale_min) {
    const double ratio = 1.0 + 2.0 / (lv.size * p.scale_max);
    const int n = static_cast<int>(std::ceil(std::log(p.scale_max / p.scale_min) / std::log(ratio))) + 1;
    const double q = std::pow(p.scale_max / p.scale_min, 1.0 / (n - 1));
    for (int k = 0; k < n; ++k) lv.scales.push_back(p.scale_min * std::pow(q, k));
  } else {
    lv.scales.push_back(p.scale_min);
  }
}

void validate(const cv::Mat& templ, const cv::Mat& mask, const ModelParams& p) {
  if (templ.type() != CV_8UC1) throw std::invalid_argument("MatchModel::train: template must be CV_8UC1");
  if (templ.cols < 8 || templ.rows < 8) throw std::invalid_argument("MatchModel::train: template smaller than 8x8");
  if (!mask.empty() && (mask.type() != CV_8UC1 || mask.size() != templ.size()))
    throw std::invalid_argument("MatchModel::train: mask must be CV_8UC1 of the template's size");
  if (!(p.angle_max_deg >= p.angle_min_deg))
    throw std::invalid_argument("MatchModel::train: angle_max_deg < angle_min_deg");
  if (!(p.scale_min > 0 && p.scale_max >= p.scale_min))
    throw std::invalid_argument("MatchModel::train: need 0 < scale_min <= scale_max");
  if (p.pyramid_levels < 0 || p.pyramid_levels > 8)
    throw std::invalid_argument("MatchModel::train: pyramid_levels must be 0..8");
}

// ---- scoring --------------------------------------------------------------------------------

struct Scorer {
  const ModelData& md;
  SearchScratch& s;

  bool budget_spent() const {
    return s.params.work_budget > 0 && s.stats.work >= s.params.work_budget;
  }

  // Similarity of pose p at box top-left (x, y) on level l; -2 when the box leaves the image.
  double at(int l, int p, int x, int y) const {
    return at(l, md.levels[static_cast<std::size_t>(l)].poses[static_cast<std::size_t>(p)], x, y);
  }

  double at(int l, const SpanTemplate& t, int x, int y) const {
    const cv::Mat& img = s.pyr[static_cast<std::size_t>(l)];
    if (x < 0 || y < 0 || x + t.box_w > img.cols || y + t.box_h > img.rows) return -2;
    const std::uint8_t* ptr = img.ptr<std::uint8_t>(y) + x;
    const std::size_t stride = img.step[0];
    s.stats.work += t.n;
    Sums sums;
    std::int64_t sad = 0;
    if (md.search_method == ScoreMethod::l1) {
      sad = s.k->sad(t, ptr, stride);
    } else {
      s.k->sums(t, ptr, stride, sums);
    }
    return detail::similarity(md.search_method, t, sums, sad);
  }
};

void build_integrals(const cv::Mat& img, SearchScratch& s) {
  const int W = img.cols + 1, H = img.rows + 1;
  s.integ_w = W;
  s.integ.assign(static_cast<std::size_t>(W) * static_cast<std::size_t>(H), 0);
  s.integ2.assign(s.integ.size(), 0);
  for (int y = 0; y < img.rows; ++y) {
    const std::uint8_t* r = img.ptr<std::uint8_t>(y);
    std::int64_t row = 0, row2 = 0;
    const std::size_t o = static_cast<std::size_t>(y + 1) * static_cast<std::size_t>(W);
    const std::size_t oprev = static_cast<std::size_t>(y) * static_cast<std::size_t>(W);
    for (int x = 0; x < img.cols; ++x) {
      row += r[x];
      row2 += r[x] * r[x];
      s.integ[o + static_cast<std::size_t>(x) + 1] = s.integ[oprev + static_cast<std::size_t>(x) + 1] + row;
      s.integ2[o + static_cast<std::size_t>(x) + 1] = s.integ2[oprev + static_cast<std::size_t>(x) + 1] + row2;
    }
  }
}

// ---- pose grid helpers -------------------------------------------------------------------------

int angle_index(const Level& lv, double a) {
  const int n = static_cast<int>(lv.angles.size());
  if (n == 1) return 0;
  double k = (a - lv.angle0) / lv.angle_step;
  if (lv.full_turn) {
    long r = std::lround(k) % n;
    return static_cast<int>(r < 0 ? r + n : r);
  }
  return std::clamp(static_cast<int>(std::lround(k)), 0, n - 1);
}

int scale_index(const Level& lv, double sc) {
  int best = 0;
  for (std::size_t k = 1; k < lv.scales.size(); ++k)
    if (std::abs(std::log(lv.scales[k] / sc)) < std::abs(std::log(lv.scales[static_cast<std::size_t>(best)] / sc)))
      best = static_cast<int>(k);
  return best;
}

// Angle index k + d, or -1 outside a partial range.
int angle_step_index(const Level& lv, int k, int d) {
  const int n = static_cast<int>(lv.angles.size());
  if (lv.full_turn) {
    if (std::abs(d) >= n) return -1;
    return ((k + d) % n + n) % n;
  }
  const int r = k + d;
  return r >= 0 && r < n ? r : -1;
}

int pose_of(const Level& lv, int ai, int si) { return ai * static_cast<int>(lv.scales.size()) + si; }

// Vertex of the parabola through (-1, a), (0, b), (1, c): offset in [-0.5, 0.5] and value.
void parabola(double a, double b, double c, double& off, double& value) {
  const double den = a - 2 * b + c;
  off = 0;
  value = b;
  if (den >= 0 || a < -1.5 || c < -1.5) return;
  off = std::clamp(0.5 * (a - c) / den, -0.5, 0.5);
  value = b - 0.25 * (a - c) * off;
}

// Score falls off with angle roughly like a Gaussian; a parabola through the logarithms fits that
// exactly, a plain parabola is biased towards the middle sample. Falls back to the plain one.
void log_parabola(double a, double b, double c, double& off, double& value) {
  if (a > 1e-3 && b > 1e-3 && c > 1e-3) {
    parabola(std::log(a), std::log(b), std::log(c), off, value);
    value = std::exp(value);
    return;
  }
  parabola(a, b, c, off, value);
}

// Scores of one pose around a start position, each position scored once (the radius scan and the
// climb's overlapping 3x3 neighbourhoods share them). Positions beyond the grid are scored afresh.
class PoseScores {
 public:
  PoseScores(const Scorer& sc, int l, const SpanTemplate& t, int x0, int y0) : sc_(sc), l_(l), t_(t), x0_(x0), y0_(y0) {
    v_.fill(kUnscored);
  }
  double at(int x, int y) {
    const int i = x - x0_ + kHalf, j = y - y0_ + kHalf;
    if (i < 0 || j < 0 || i >= kSide || j >= kSide) return sc_.at(l_, t_, x, y);
    double& v = v_[static_cast<std::size_t>(j * kSide + i)];
    if (v == kUnscored) v = sc_.at(l_, t_, x, y);
    return v;
  }

 private:
  static constexpr int kHalf = 9;  // radius 2 + 6 climb steps + 1 neighbour
  static constexpr int kSide = 2 * kHalf + 1;
  static constexpr double kUnscored = -10;
  const Scorer& sc_;
  int l_;
  const SpanTemplate& t_;
  int x0_, y0_;
  std::array<double, kSide * kSide> v_;
};

// Best position of one pose near the box top-left (x, y): hill climb on 3x3 neighbourhoods.
PosePeak climb(const Scorer& sc, int l, const SpanTemplate& t, int pose, int x, int y, int radius) {
  PosePeak pk;
  pk.pose = pose;
  PoseScores scores(sc, l, t, x, y);
  int cx = x, cy = y;
  if (radius > 1) {
    double best = -3;
    for (int dy = -radius; dy <= radius; ++dy)
      for (int dx = -radius; dx <= radius; ++dx) {
        const double v = scores.at(x + dx, y + dy);
        if (v > best) best = v, cx = x + dx, cy = y + dy;
      }
  }
  for (int it = 0; it < 6; ++it) {
    int bx = cx, by = cy;
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx)
        if (scores.at(cx + dx, cy + dy) > scores.at(bx, by)) bx = cx + dx, by = cy + dy;
    if (scores.at(cx, cy) <= -2) return pk;
    if (bx == cx && by == cy) break;
    cx = bx;
    cy = by;
  }
  double g[3][3];
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx) g[dy + 1][dx + 1] = scores.at(cx + dx, cy + dy);
  if (g[1][1] <= -2) return pk;
  pk.bx = cx;
  pk.by = cy;
  pk.score = g[1][1];
  double vx = 0, vy = 0;
  log_parabola(g[1][0], g[1][1], g[1][2], pk.sx, vx);
  log_parabola(g[0][1], g[1][1], g[2][1], pk.sy, vy);
  pk.peak = vx + vy - g[1][1];
  return pk;
}

double threshold_at(double min_score, int level) {
  return min_score > 0 ? min_score * std::pow(kRelaxPerLevel, level) : min_score;
}

// Centre of candidate c (found on level l+1) in level l coordinates. Level l+1 pixel i lies on
// level l pixel 2i, and the two levels' template centres differ by d (template px).
cv::Point2d predict_centre(const ModelData& md, int l, const Candidate& c) {
  const Level& lv = md.levels[static_cast<std::size_t>(l)];
  const Level& up = md.levels[static_cast<std::size_t>(l + 1)];
  const double dxt = lv.ctx - 2 * up.ctx, dyt = lv.cty - 2 * up.cty;
  const double ca = std::cos(deg2rad(c.angle)), sa = std::sin(deg2rad(c.angle));
  return {2 * c.x + c.scale * (ca * dxt + sa * dyt), 2 * c.y + c.scale * (-sa * dxt + ca * dyt)};
}

// Refines candidate c on level l around the predicted centre. Returns false when it drops out.
bool refine_level(const Scorer& sc, int l, Candidate& c, cv::Point2d centre, int radius) {
  const Level& lv = sc.md.levels[static_cast<std::size_t>(l)];
  double x = centre.x, y = centre.y;
  const int a0 = angle_index(lv, c.angle), s0 = scale_index(lv, c.scale);
  const bool multi_scale = lv.scales.size() > 1;
  std::vector<PosePeak>& peaks = sc.s.peaks;
  peaks.clear();
  auto score_pose = [&](int ai, int si) -> const PosePeak* {
    if (ai < 0 || si < 0 || si >= static_cast<int>(lv.scales.size())) return nullptr;
    const int p = pose_of(lv, ai, si);
    for (const PosePeak& pk : peaks)
      if (pk.pose == p) return &pk;
    const SpanTemplate& t = lv.poses[static_cast<std::size_t>(p)];
    const int bx = static_cast<int>(std::lround(x - t.cx)), by = static_cast<int>(std::lround(y - t.cy));
    peaks.push_back(climb(sc, l, t, p, bx, by, radius));
    return &peaks.back();
  };
  const double threshold = threshold_at(sc.s.bar, l);
  // A candidate whose nearest pose scores under kAbandonShare of the threshold will not climb to
  // it on the neighbouring poses: spare their climbs.
  const PosePeak* nearest = score_pose(a0, s0);
  if (nearest && nearest->valid()) {
    if (nearest->score < kAbandonShare * threshold) return false;
    // The other poses start from the nearest one's peak, a neighbouring angle peaks within a pixel
    // of it: a 3x3 start instead of the whole radius.
    const SpanTemplate& tn = lv.poses[static_cast<std::size_t>(nearest->pose)];
    x = nearest->bx + tn.cx;
    y = nearest->by + tn.cy;
    radius = 1;
  }
  // The three nearest angles (x three scales), extended while the best sits on the edge.
  int best_a = a0, best_s = s0;
  double best_peak = -3;
  for (int da = -1; da <= 1; ++da)
    for (int ds = multi_scale ? -1 : 0; ds <= (multi_scale ? 1 : 0); ++ds) {
      const PosePeak* pk = score_pose(angle_step_index(lv, a0, da), s0 + ds);
      if (pk && pk->valid() && pk->peak > best_peak)
        best_peak = pk->peak, best_a = angle_step_index(lv, a0, da), best_s = s0 + ds;
    }
  for (int guard = 0; guard < 3 && best_peak > -2; ++guard) {
    bool moved = false;
    for (int da = -1; da <= 1; ++da)
      for (int ds = multi_scale ? -1 : 0; ds <= (multi_scale ? 1 : 0); ++ds) {
        const int ai = angle_step_index(lv, best_a, da);
        const PosePeak* pk = score_pose(ai, best_s + ds);
        if (pk && pk->valid() && pk->peak > best_peak + 1e-12) {
          best_peak = pk->peak;
          best_a = ai;
          best_s += ds;
          moved = true;
        }
      }
    if (!moved) break;
  }
  const PosePeak* best = score_pose(best_a, best_s);
  if (!best || !best->valid() || best->score < threshold) return false;

  // Sub-step angle and scale from parabolas through the neighbouring poses' peaks.
  double angle = lv.angles[static_cast<std::size_t>(best_a)];
  const PosePeak* am = score_pose(angle_step_index(lv, best_a, -1), best_s);
  const PosePeak* ap = score_pose(angle_step_index(lv, best_a, 1), best_s);
  double angle_off = 0, peak = best->peak;
  if (am && ap && am->valid() && ap->valid()) {
    log_parabola(am->peak, best->peak, ap->peak, angle_off, peak);
    angle += angle_off * lv.angle_step;
  }
  double scale = lv.scales[static_cast<std::size_t>(best_s)];
  if (multi_scale) {
    const PosePeak* sm = score_pose(best_a, best_s - 1);
    const PosePeak* sp = score_pose(best_a, best_s + 1);
    if (sm && sp && sm->valid() && sp->valid()) {
      double off = 0, v = 0;
      parabola(sm->peak, best->peak, sp->peak, off, v);
      const double q = lv.scales[static_cast<std::size_t>(best_s + 1)] / scale;
      scale *= std::pow(q, off);
    }
  }
  const SpanTemplate& t = lv.poses[static_cast<std::size_t>(best->pose)];
  c.x = best->bx + t.cx + best->sx;
  c.y = best->by + t.cy + best->sy;
  // The fitted angle lies between two grid poses: so does the centre.
  const PosePeak* nb = angle_off < 0 ? am : ap;
  if (angle_off != 0 && nb && nb->valid()) {
    const SpanTemplate& tn = lv.poses[static_cast<std::size_t>(nb->pose)];
    const double w = std::abs(angle_off);
    c.x += w * (nb->bx + tn.cx + nb->sx - c.x);
    c.y += w * (nb->by + tn.cy + nb->sy - c.y);
  }
  c.angle = angle;
  c.scale = scale;
  c.score = best->score;
  c.peak = std::max(peak, best->score);
  return true;
}

// ---- top level -------------------------------------------------------------------------------

// Window statistics for one window shape, computed on first use in this search. Entries are reused
// across searches (their buffers keep their capacity); s.windows_used counts the valid ones.
const WindowStats& window_stats(SearchScratch& s, const cv::Mat& img, int w, int h) {
  for (std::size_t i = 0; i < s.windows_used; ++i)
    if (s.windows[i].w == w && s.windows[i].h == h) return s.windows[i];
  if (s.windows_used == s.windows.size()) s.windows.emplace_back();
  WindowStats& ws = s.windows[s.windows_used++];
  ws.w = w;
  ws.h = h;
  ws.cols = img.cols - w + 1;
  const int rows = img.rows - h + 1;
  ws.inv_sd.assign(static_cast<std::size_t>(std::max(0, ws.cols)) * static_cast<std::size_t>(std::max(0, rows)), 0.0f);
  const std::size_t W = static_cast<std::size_t>(s.integ_w);
  const double nb = static_cast<double>(w) * h;
  for (int y = 0; y < rows; ++y)
    for (int x = 0; x < ws.cols; ++x) {
      auto at = [&](const std::vector<std::int64_t>& v, int xx, int yy) {
        return v[static_cast<std::size_t>(yy) * W + static_cast<std::size_t>(xx)];
      };
      const auto box = [&](const std::vector<std::int64_t>& v) {
        return at(v, x + w, y + h) - at(v, x, y + h) - at(v, x + w, y) + at(v, x, y);
      };
      const double s1 = static_cast<double>(box(s.integ)), s2 = static_cast<double>(box(s.integ2));
      const double var = (s2 - s1 * s1 / nb) / nb;
      ws.inv_sd[static_cast<std::size_t>(y) * static_cast<std::size_t>(ws.cols) + static_cast<std::size_t>(x)] =
          var > 0.25 ? static_cast<float>(1.0 / std::sqrt(var)) : 0.0f;
    }
  return ws;
}

// Row prefix sums of the top level for the exact windows: pre[y * (cols + 1) + x] = sum of row y's
// first x pixels (and of their squares).
void build_row_prefix(const cv::Mat& img, SearchScratch& s) {
  const std::size_t pw = static_cast<std::size_t>(img.cols) + 1;
  s.pre1.assign(pw * static_cast<std::size_t>(img.rows), 0);
  s.pre2.assign(s.pre1.size(), 0);
  for (int y = 0; y < img.rows; ++y) {
    const std::uint8_t* r = img.ptr<std::uint8_t>(y);
    std::int32_t* p1 = s.pre1.data() + static_cast<std::size_t>(y) * pw;
    std::int32_t* p2 = s.pre2.data() + static_cast<std::size_t>(y) * pw;
    for (int x = 0; x < img.cols; ++x) {
      p1[x + 1] = p1[x] + r[x];
      p2[x + 1] = p2[x] + r[x] * r[x];
    }
  }
}

// 1 / grey-level sd over one pose's care pixels, for box top-lefts (xlo + i, y), i < n.
const float* exact_inv_sd(SearchScratch& s, const std::vector<CareRun>& runs, std::int64_t care, int cols, int y,
                          int xlo, int n) {
  s.inv_row.resize(static_cast<std::size_t>(n));
  s.k->care_inv_sd(detail::CareRows{runs.data(), runs.size(), care}, s.pre1.data(), s.pre2.data(),
                   static_cast<std::size_t>(cols) + 1, y, xlo, n, s.inv_row.data());
  return s.inv_row.data();
}

// The best exact similarity at box top-left (bx, by) of pose p on level l and of its two angle
// neighbours (each moved to keep the centre), as the candidate's top-level score.
double exact_top_score(const Scorer& sc, int l, int p, int bx, int by) {
  const Level& lv = sc.md.levels[static_cast<std::size_t>(l)];
  const int ns = static_cast<int>(lv.scales.size());
  const int ai = p / ns, si = p % ns;
  const SpanTemplate& t0 = lv.poses[static_cast<std::size_t>(p)];
  const double cx = bx + t0.cx, cy = by + t0.cy;
  double best = -2;
  for (int d = -1; d <= 1; ++d) {
    const int a = angle_step_index(lv, ai, d);
    if (a < 0) continue;
    const SpanTemplate& t = lv.poses[static_cast<std::size_t>(pose_of(lv, a, si))];
    best = std::max(best, sc.at(l, t, static_cast<int>(std::lround(cx - t.cx)), static_cast<int>(std::lround(cy - t.cy))));
  }
  return best;
}

// Screening at the top level: for every pose and position, an NCC whose numerator is exact (the
// zero-mean template against the image, quad-row kernel) and whose window variance comes from the
// axis-aligned window approximating the pose's footprint (integral images). The best pose per centre
// pixel is kept.
void scan_top(const Scorer& sc, int L, int density, const cv::Rect2d& centre_roi) {
  const Level& lv = sc.md.levels[static_cast<std::size_t>(L)];
  SearchScratch& s = sc.s;
  const cv::Mat& img = s.pyr[static_cast<std::size_t>(L)];
  s.best.create(img.rows, img.cols, CV_32F);
  for (int y = 0; y < img.rows; ++y) std::fill_n(s.best.ptr<float>(y), img.cols, -3.0f);  // setTo allocates
  s.best_pose.create(img.rows, img.cols, CV_32S);
  if (lv.exact_windows) build_row_prefix(img, s);
  else build_integrals(img, s);
  std::size_t stride = 0;
  detail::build_quad_rows(img, s.quad_rows, stride);
  s.windows_used = 0;
  const std::size_t ostride = static_cast<std::size_t>(img.cols) + 16;
  s.num.resize(4 * ostride);
  for (std::size_t p = 0; p < lv.poses.size(); ++p) {
    if (sc.budget_spent()) {
      s.stats.budget_exhausted = true;
      break;
    }
    const SpanTemplate& t = lv.poses[p];
    const QuadTemplate& pt = lv.screens[static_cast<std::size_t>(density)][p];
    const int nx = img.cols - t.box_w + 1, ny = img.rows - t.box_h + 1;
    if (nx <= 0 || ny <= 0 || pt.inv_norm == 0) continue;
    const WindowStats* ws = lv.exact_windows ? nullptr : &window_stats(s, img, pt.win_w, pt.win_h);
    const int cxi = static_cast<int>(std::floor(t.cx)), cyi = static_cast<int>(std::floor(t.cy));
    // Only box positions whose centre lies in the centre ROI (the region around it holds the boxes).
    const int ylo = std::max(0, static_cast<int>(std::ceil(centre_roi.y)) - cyi);
    const int yhi = std::min(ny - 1, static_cast<int>(std::floor(centre_roi.y + centre_roi.height)) - cyi);
    const int xlo = std::max(0, static_cast<int>(std::ceil(centre_roi.x)) - cxi);
    const int xhi = std::min(nx - 1, static_cast<int>(std::floor(centre_roi.x + centre_roi.width)) - cxi);
    const int n = xhi - xlo + 1;
    if (n <= 0) continue;
    const float inv_norm = static_cast<float>(pt.inv_norm);
    for (int y0 = ylo; y0 <= yhi; y0 += 4) {
      s.k->screen(pt, s.quad_rows.data() + xlo, stride, y0, n, s.num.data(), ostride);
      for (int r = 0; r < 4 && y0 + r <= yhi; ++r) {
        const int y = y0 + r;
        const std::int32_t* num = s.num.data() + static_cast<std::size_t>(r) * ostride;
        const float* inv =
            ws ? ws->inv_sd.data() + static_cast<std::size_t>(y + pt.win_y) * static_cast<std::size_t>(ws->cols) + pt.win_x + xlo
               : exact_inv_sd(s, lv.care_runs[p], t.n, img.cols, y, xlo, n);
        s.k->update_best(num, inv, inv_norm, n, s.best.ptr<float>(y + cyi) + cxi + xlo,
                         s.best_pose.ptr<int>(y + cyi) + cxi + xlo, static_cast<int>(p));
      }
      s.stats.work += t.n * n * std::min(4, yhi - y0 + 1);
    }
  }
  // Local maxima of the best-pose map above the relaxed threshold.
  // L1 and L2 are screened by correlation too; their own score decides from the next level on.
  const double screen_min = sc.md.search_method == ScoreMethod::ncc ? s.params.min_score : std::min(s.params.min_score, 0.5);
  const float thr = static_cast<float>(threshold_at(screen_min, L));
  s.top.clear();
  for (int y = 0; y < img.rows; ++y) {
    for (int x = 0; x < img.cols; ++x) {
      const float v = s.best.at<float>(y, x);
      if (v < thr || v <= -2 || x < centre_roi.x || x > centre_roi.x + centre_roi.width) continue;
      bool is_max = true;
      for (int dy = -1; dy <= 1 && is_max; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = x + dx, yy = y + dy;
          if ((dx == 0 && dy == 0) || xx < 0 || yy < 0 || xx >= img.cols || yy >= img.rows) continue;
          const float u = s.best.at<float>(yy, xx);
          // Ties go to the first in raster order so a plateau yields one candidate.
          if (u > v || (u == v && (dy < 0 || (dy == 0 && dx < 0)))) {
            is_max = false;
            break;
          }
        }
      if (!is_max) continue;
      const int p = s.best_pose.at<int>(y, x);
      const SpanTemplate& t = lv.poses[static_cast<std::size_t>(p)];
      // Centre of the pose at this centre pixel (undo the floor used to index the map).
      const double cxp = x + (t.cx - std::floor(t.cx)), cyp = y + (t.cy - std::floor(t.cy));
      // The screen only proposes: its window stands in for the pose's footprint, and where the two
      // differ (a turned pose's corners on an edge, the window on a flat patch) it can score chance
      // far above 1 and push true matches past the candidate cap. Ranked by the exact score of the
      // pose and its two angle neighbours at this pixel.
      const int bx = x - static_cast<int>(std::floor(t.cx)), by = y - static_cast<int>(std::floor(t.cy));
      const double exact = exact_top_score(sc, L, p, bx, by);
      if (exact < thr) continue;
      s.top.push_back(Candidate{cxp, cyp, t.angle_deg, t.scale, exact});
    }
  }
  std::sort(s.top.begin(), s.top.end(), [](const Candidate& a, const Candidate& b) { return a.score > b.score; });
  // Near-duplicates at the top (one part seen at neighbouring pixels) are refined once.
  const double r = kTopDuplicateRadius;
  // The first 4 x max_matches + 8, and any more within kTopScoreSpread of the best: where the top
  // cannot tell the part from its like (a photograph's smooth patches at 24 px) the true match can
  // rank far down among near-equal ones, and only refinement tells them apart.
  const std::size_t keep = static_cast<std::size_t>(4 * std::max(1, s.params.max_matches) + 8);
  const double close = s.top.empty() ? 0.0 : s.top.front().score - kTopScoreSpread;
  std::size_t out = 0;
  for (std::size_t i = 0; i < s.top.size() && (out < keep || (s.top[i].score >= close && out < kMaxTopCandidates)); ++i) {
    bool dup = false;
    for (std::size_t j = 0; j < out && !dup; ++j)
      dup = std::hypot(s.top[i].x - s.top[j].x, s.top[i].y - s.top[j].y) < r;
    if (!dup) s.top[out++] = s.top[i];
  }
  s.top.resize(out);
  s.stats.top_candidates = static_cast<int>(out);
}

// Alternate phases: see kMinAlternateSteps. Only for the first `places` candidates (those the
// keep rule guarantees), each scored once per top angle at its centre.
void add_alternate_angles(const Scorer& sc, int L, std::size_t places) {
  const Level& lv = sc.md.levels[static_cast<std::size_t>(L)];
  SearchScratch& s = sc.s;
  const int na = static_cast<int>(lv.angles.size());
  if (na < 2 * kMinAlternateSteps + 1) return;
  const double thr = threshold_at(sc.md.search_method == ScoreMethod::ncc ? s.params.min_score : std::min(s.params.min_score, 0.5), L);
  const std::size_t count = std::min(places, s.top.size());
  std::vector<double>& v = s.angle_scores;
  for (std::size_t i = 0; i < count; ++i) {
    const Candidate c = s.top[i];
    const int si = scale_index(lv, c.scale), a0 = angle_index(lv, c.angle);
    v.assign(static_cast<std::size_t>(na), -2.0);
    for (int a = 0; a < na; ++a) {
      const SpanTemplate& t = lv.poses[static_cast<std::size_t>(pose_of(lv, a, si))];
      v[static_cast<std::size_t>(a)] = sc.at(L, t, static_cast<int>(std::lround(c.x - t.cx)), static_cast<int>(std::lround(c.y - t.cy)));
    }
    for (int a = 0; a < na; ++a) {
      const int dm = angle_step_index(lv, a, -1), dp = angle_step_index(lv, a, 1);
      const double va = v[static_cast<std::size_t>(a)];
      if ((dm >= 0 && v[static_cast<std::size_t>(dm)] > va) || (dp >= 0 && v[static_cast<std::size_t>(dp)] >= va)) continue;
      int apart = std::abs(a - a0);
      if (lv.full_turn) apart = std::min(apart, na - apart);
      if (apart < kMinAlternateSteps || va < thr || va < c.score - kTopScoreSpread) continue;
      s.top.push_back(Candidate{c.x, c.y, lv.angles[static_cast<std::size_t>(a)], c.scale, va});
    }
  }
  std::stable_sort(s.top.begin(), s.top.end(), [](const Candidate& a, const Candidate& b) { return a.score > b.score; });
  s.stats.top_candidates = static_cast<int>(s.top.size());
}

// Angle-blind top: every candidate position is also tried from angles spread over the range.
void add_angle_seeds(const Level& top, const ModelParams& p, SearchScratch& s) {
  const double spacing = kSeedSpacingSteps * top.angle_step;
  const double range = top.full_turn ? 360.0 : p.angle_max_deg - p.angle_min_deg;
  const int n = std::max(1, static_cast<int>(std::ceil(range / spacing)));
  const std::size_t count = s.top.size();
  for (std::size_t i = 0; i < count; ++i)
    for (int k = 1; k < n; ++k) {
      Candidate c = s.top[i];
      c.angle += k * range / n;
      if (!top.full_turn && c.angle > p.angle_max_deg) c.angle -= range;
      s.top.push_back(c);
    }
}

// ---- overlap ----------------------------------------------------------------------------------

double overlap(const Match& a, const Match& b, cv::Size ts);

// Greedy non-maximum suppression of `found` into `out`, at most n, sorted by score. Overlapping
// matches are decided by the correlation at their sub-pixel pose (fit_score), not their grid score:
// a symmetric part's phases (a slab either way round, a polygon's corners) score within the grid's
// quantisation of each other (0.959 against 0.958 at the grid, 0.962 against 0.970 at their true
// poses), and the grid's ranking of them is noise.
void suppress(std::vector<Match>& found, const SearchParams& params, cv::Size ts, std::size_t n,
              std::vector<Match>& out) {
  out.clear();
  std::sort(found.begin(), found.end(), [](const Match& a, const Match& b) { return a.fit_score > b.fit_score; });
  for (const Match& m : found) {
    if (out.size() >= n) break;
    bool suppressed = false;
    for (const Match& o : out) suppressed = suppressed || overlap(m, o, ts) > params.max_overlap;
    if (!suppressed) out.push_back(m);
  }
  std::stable_sort(out.begin(), out.end(), [](const Match& a, const Match& b) { return a.score > b.score; });
}

// Once max_matches distinct matches are found, a further candidate matters only if it can beat the
// weakest of them: its refinement is then held to that score (relaxed per level like min_score),
// so candidates that cannot win drop out at the first level below the top instead of being
// refined at full resolution. Held a grid's quantisation below it (kBarSlack): a candidate whose
// grid score ties the weakest may still fit a higher peak (see suppress).
constexpr double kBarSlack = 0.01;
// Whether no candidate of this search reached this pose on level l before c: the steps below
// depend only on the pose, so a second one would end as the same match (suppressed as its own
// duplicate) after repeating every climb. Exact equality: two climbs that end on the same peak
// give the same doubles.
bool first_to_reach(SearchScratch& s, int l, const Candidate& c) {
  auto& reached = s.reached[static_cast<std::size_t>(l)];
  const std::array<double, 4> pose{c.x, c.y, c.angle, c.scale};
  if (std::find(reached.begin(), reached.end(), pose) != reached.end()) return false;
  reached.push_back(pose);
  return true;
}

void raise_bar(SearchScratch& s, cv::Size ts) {
  const std::size_t n = static_cast<std::size_t>(std::max(1, s.params.max_matches));
  if (s.found.size() < n) return;
  suppress(s.found, s.params, ts, n, s.kept);
  if (s.kept.size() == n) s.bar = std::max(s.bar, s.kept.back().score - kBarSlack);
}

struct Quad {
  double x[4], y[4];
};

Quad match_box(const Match& m, cv::Size ts) {
  const double hw = 0.5 * ts.width * m.scale, hh = 0.5 * ts.height * m.scale;
  const double c = std::cos(deg2rad(m.angle_deg)), s = std::sin(deg2rad(m.angle_deg));
  const double ux[4] = {-hw, hw, hw, -hw}, uy[4] = {-hh, -hh, hh, hh};
  Quad q{};
  for (int i = 0; i < 4; ++i) {
    q.x[i] = m.center_px.x + c * ux[i] + s * uy[i];
    q.y[i] = m.center_px.y - s * ux[i] + c * uy[i];
  }
  return q;
}

double polygon_area(const double* x, const double* y, int n) {
  double a = 0;
  for (int i = 0; i < n; ++i) {
    const int j = (i + 1) % n;
    a += x[i] * y[j] - x[j] * y[i];
  }
  return 0.5 * std::abs(a);
}

// Intersection area of two convex quads (Sutherland-Hodgman, fixed-size buffers).
double intersection_area(const Quad& a, const Quad& b) {
  double px[16], py[16], qx[16], qy[16];
  int n = 4;
  for (int i = 0; i < 4; ++i) px[i] = a.x[i], py[i] = a.y[i];
  // Orientation of b so that "inside" is on the same side for every edge.
  double orient = 0;
  for (int i = 0; i < 4; ++i) {
    const int j = (i + 1) % 4;
    orient += b.x[i] * b.y[j] - b.x[j] * b.y[i];
  }
  const double sgn = orient >= 0 ? 1 : -1;
  for (int e = 0; e < 4 && n > 0; ++e) {
    const double ex0 = b.x[e], ey0 = b.y[e], ex1 = b.x[(e + 1) % 4], ey1 = b.y[(e + 1) % 4];
    auto side = [&](double xx, double yy) { return sgn * ((ex1 - ex0) * (yy - ey0) - (ey1 - ey0) * (xx - ex0)); };
    int m = 0;
    for (int i = 0; i < n; ++i) {
      const int j = (i + 1) % n;
      const double si = side(px[i], py[i]), sj = side(px[j], py[j]);
      if (si >= 0) qx[m] = px[i], qy[m] = py[i], ++m;
      if ((si >= 0) != (sj >= 0)) {
        const double t = si / (si - sj);
        qx[m] = px[i] + t * (px[j] - px[i]);
        qy[m] = py[i] + t * (py[j] - py[i]);
        ++m;
      }
    }
    n = std::min(m, 16);
    for (int i = 0; i < n; ++i) px[i] = qx[i], py[i] = qy[i];
  }
  return n >= 3 ? polygon_area(px, py, n) : 0.0;
}

double overlap(const Match& a, const Match& b, cv::Size ts) {
  const Quad qa = match_box(a, ts), qb = match_box(b, ts);
  const double ia = intersection_area(qa, qb);
  const double ua = polygon_area(qa.x, qa.y, 4) + polygon_area(qb.x, qb.y, 4) - ia;
  return ua > 0 ? ia / ua : 0.0;
}

// The runs of care pixels of a pose, row by row (what the exact windows sum over).
std::vector<CareRun> care_runs_of(const SpanTemplate& t) {
  std::vector<CareRun> runs;
  for (const detail::Span& sp : t.spans) {
    int start = -1;
    for (int j = 0; j <= sp.len; ++j) {
      const bool care = j < sp.len && t.m[static_cast<std::size_t>(sp.off + j)] != 0;
      if (care && start < 0) start = j;
      if (!care && start >= 0) {
        runs.push_back({sp.dy, sp.dx + start, j - start});
        start = -1;
      }
    }
  }
  return runs;
}

// How faithfully the box window stands in for the care pixels on this level's own template: the
// care pixels' grey-level spread over the whole box's (for the model's description). A screened
// score is the exact correlation times this ratio where the scene shows what the template's
// don't-care pixels show (a washer's belt through its bore, at the top, spreads the box's grey
// levels five times the ring's).
double window_fidelity(const cv::Mat& t, const cv::Mat& m) {
  const double care = care_stddev(t, m), box = care_stddev(t, cv::Mat());
  return box > 0 ? std::min(1.0, care / box) : 1.0;
}

// Every care pixel of the full-resolution template as points (see CarePoints).
CarePoints care_points_of(const cv::Mat& templ, const cv::Mat& mask) {
  CarePoints cp;
  const double ctx = (templ.cols - 1) / 2.0, cty = (templ.rows - 1) / 2.0;
  double sum = 0;
  for (int y = 0; y < templ.rows; ++y)
    for (int x = 0; x < templ.cols; ++x) {
      if (!mask.at<std::uint8_t>(y, x)) continue;
      cp.px.push_back(static_cast<float>(x - ctx));
      cp.py.push_back(static_cast<float>(y - cty));
      cp.t.push_back(templ.at<std::uint8_t>(y, x));
      sum += templ.at<std::uint8_t>(y, x);
    }
  const float mean = static_cast<float>(sum / static_cast<double>(cp.t.size()));
  for (float& v : cp.t) {
    v -= mean;
    cp.t_norm2 += static_cast<double>(v) * v;
  }
  cp.x_min = *std::min_element(cp.px.begin(), cp.px.end()), cp.x_max = *std::max_element(cp.px.begin(), cp.px.end());
  cp.y_min = *std::min_element(cp.py.begin(), cp.py.end()), cp.y_max = *std::max_element(cp.py.begin(), cp.py.end());
  return cp;
}

// Screening forms and the angle-blind test of the top level.
// One screen window per orientation (nearer 0 or nearer 90 deg) for the whole level: the smallest
// any pose of it has. Each pose's box is trimmed to its care pixels, so its own window (the
// template's size, clipped to the box) would vary from angle to angle, and the search computes
// every distinct window's statistics over the whole level: a fifth more search time on a disc.
void share_windows(const std::vector<SpanTemplate>& poses, std::vector<QuadTemplate>& screens) {
  auto turned = [](const SpanTemplate& t) {
    const double rad = t.angle_deg * std::numbers::pi / 180.0;
    return std::abs(std::sin(rad)) > std::abs(std::cos(rad));
  };
  int w[2] = {std::numeric_limits<int>::max(), std::numeric_limits<int>::max()}, h[2] = {w[0], w[1]};
  for (std::size_t p = 0; p < poses.size(); ++p) {
    const int k = turned(poses[p]) ? 1 : 0;
    w[k] = std::min(w[k], screens[p].win_w);
    h[k] = std::min(h[k], screens[p].win_h);
  }
  for (std::size_t p = 0; p < poses.size(); ++p) {
    const SpanTemplate& t = poses[p];
    QuadTemplate& q = screens[p];
    const int k = turned(t) ? 1 : 0;
    q.win_w = w[k];
    q.win_h = h[k];
    q.win_x = std::clamp(static_cast<int>(std::lround(t.cx - (q.win_w - 1) / 2.0)), 0, t.box_w - q.win_w);
    q.win_y = std::clamp(static_cast<int>(std::lround(t.cy - (q.win_h - 1) / 2.0)), 0, t.box_h - q.win_h);
  }
}

void prepare_scan_level(Level& lv, const ModelParams& params, std::size_t& bytes) {
  const double care_share = static_cast<double>(cv::countNonZero(lv.mask)) / static_cast<double>(lv.mask.total());
  lv.window_fidelity = window_fidelity(lv.templ, lv.mask);
  // The box window also holds whatever the scene shows around and inside the part: once a large
  // part of the box is don't-care, the scene decides the screen's denominator, not the part.
  lv.exact_windows = care_share < kMinBoxCareShare;
  if (lv.exact_windows) {
    lv.care_runs.resize(lv.poses.size());
    for (std::size_t p = 0; p < lv.poses.size(); ++p) {
      lv.care_runs[p] = care_runs_of(lv.poses[p]);
      bytes += lv.care_runs[p].size() * sizeof(CareRun);
    }
  }
  lv.angle_blind = params.angle_max_deg > params.angle_min_deg &&
                   self_similarity(lv.templ, lv.mask, 2 * lv.angle_step) > kTopAngleBlindNcc;
  lv.screens.assign(kScreenDensities, {});
  lv.screen_care.assign(kScreenDensities, 0.0);
  for (int d = 0; d < kScreenDensities; ++d) {
    std::vector<QuadTemplate>& screens = lv.screens[static_cast<std::size_t>(d)];
    screens.resize(lv.poses.size());
    std::int64_t care = 0;
    for (std::size_t p = 0; p < lv.poses.size(); ++p) {
      detail::make_quad_template(lv.poses[p], lv.templ.size(), screens[p], 1 << d);
      bytes += screens[p].bytes();
      care += screens[p].care;
    }
    share_windows(lv.poses, screens);
    lv.screen_care[static_cast<std::size_t>(d)] = static_cast<double>(care) / static_cast<double>(lv.poses.size());
  }
}

// The largest correlation chance gives a scan of level l at density d over centres in roi
// (full-resolution px).
double scan_noise(const Level& lv, int l, int d, const cv::Rect& roi) {
  const double f = std::ldexp(1.0, -l);
  const double positions = (roi.width * f + 1) * (roi.height * f + 1);
  const double poses = static_cast<double>(lv.poses.size());
  const double care = std::max(1.0, lv.screen_care[static_cast<std::size_t>(d)]);
  return std::sqrt(2.0 * std::log(std::max(2.0, positions * poses)) / care);
}

// The sparsest screen of the top level L whose chance correlation over centres in roi stays below
// kMaxScanNoise (the full screen is used whatever its figure).
int screen_density(const Level& top, int L, const cv::Rect& roi) {
  int d = 0;
  while (d + 1 < kScreenDensities && scan_noise(top, L, d + 1, roi) <= kMaxScanNoise) ++d;
  return d;
}

}  // namespace

// ---- MatchModel ---------------------------------------------------------------------------------

namespace {

// The levels 0..L of a model (fewer where the template runs out of pixels or care).
void build_levels(ModelData& md, int L) {
  md.levels.clear();
  md.bytes = 0;
  const ModelParams& params = md.params;
  cv::Mat t = md.templ, m = md.mask;
  for (int l = 0; l <= L; ++l) {
    if (l > 0) {
      cv::Mat t2, m2;
      cv::pyrDown(t, t2);
      cv::pyrDown(m, m2);
      cv::compare(m2, 250, m2, cv::CMP_GE);
      t = t2;
      m = m2;
      if (t.cols < 4 || t.rows < 4 || cv::countNonZero(m) == 0) break;
    }
    Level lv;
    lv.templ = t;
    lv.mask = m;
    lv.ctx = (t.cols - 1) / 2.0;
    lv.cty = (t.rows - 1) / 2.0;
    lv.size = std::max(t.cols, t.rows);
    build_pose_grid(lv, params, l == 0);
    lv.poses.resize(lv.angles.size() * lv.scales.size());
    for (std::size_t ai = 0; ai < lv.angles.size(); ++ai)
      for (std::size_t si = 0; si < lv.scales.size(); ++si) {
        SpanTemplate& st = lv.poses[ai * lv.scales.size() + si];
        detail::make_span_template(t, m, lv.angles[ai], lv.scales[si], st, true);
        // The searched region grows by the whole turned box (its centre's reach): unchanged by the trim.
        lv.max_box = std::max({lv.max_box, st.turned_w, st.turned_h});
        st.row_care = {};
        st.row_val = {};
        st.pad_t = {};
        st.pad_m = {};
        st.spans.shrink_to_fit();
        st.t.shrink_to_fit();
        st.m.shrink_to_fit();
        md.bytes += st.bytes() + sizeof(SpanTemplate);
      }
    md.bytes += t.total() * 2;
    md.levels.push_back(std::move(lv));
  }
}

// The share of a level template's care pixels that vary independently: the mean squared step to
// the right or downward neighbour over twice the care pixels' variance (1 for white noise, about
// 1 / (4 sigma^2) for noise blurred by a Gaussian of sigma px). A smooth top level (a ring's gentle shading,
// a photograph's fine texture blurred away) has few independent pixels, and chance matches it.
double independent_share(const cv::Mat& t, const cv::Mat& m) {
  const double sd = care_stddev(t, m);
  if (sd <= 0) return 0;
  double sum = 0;
  int pairs = 0;
  for (int y = 0; y + 1 < t.rows; ++y)
    for (int x = 0; x + 1 < t.cols; ++x) {
      if (!m.at<std::uint8_t>(y, x)) continue;
      const double v = t.at<std::uint8_t>(y, x);
      if (m.at<std::uint8_t>(y, x + 1)) sum += std::pow(t.at<std::uint8_t>(y, x + 1) - v, 2), ++pairs;
      if (m.at<std::uint8_t>(y + 1, x)) sum += std::pow(t.at<std::uint8_t>(y + 1, x) - v, 2), ++pairs;
    }
  if (pairs == 0) return 0;
  return std::min(1.0, sum / pairs / (2.0 * sd * sd));
}

// Why the top level of md cannot be trusted to rank a true match above chance over a whole
// kReferenceFrame frame; empty when it can. Chance: the largest correlation of P positions x A
// poses with the worst pose's independent care pixels, sqrt(2 ln(P A) / N).
std::string unsafe_top(const ModelData& md, int L, double& chance) {
  const Level& top = md.levels.back();
  std::int64_t worst = std::numeric_limits<std::int64_t>::max(), upright = 0;
  for (const SpanTemplate& p : top.poses) worst = std::min(worst, p.n);
  upright = top.poses.front().n;
  const double share = independent_share(top.templ, top.mask);
  const double f = std::ldexp(1.0, -L);
  const double positions = (kReferenceFrame.width * f) * (kReferenceFrame.height * f);
  const double n = static_cast<double>(worst) * std::max(share, kMinIndependentShare);
  chance = n > 0 ? std::sqrt(2.0 * std::log(positions * static_cast<double>(top.poses.size())) / n) : 10.0;
  if (chance <= kMaxTopChance) return "";
  std::ostringstream o;
  o.precision(2);
  o << "at " << L << " levels the worst turned pose keeps " << worst << " care px of " << upright << ", "
    << std::fixed << share << " of them independent: chance would score " << chance;
  return o.str();
}

// The model in words: its levels, and each choice the safety rules made.
void describe(ModelData& md, int wanted, const std::string& why_fewer, const std::string& still_unsafe, double chance) {
  const Level& top = md.levels.back();
  const int L = static_cast<int>(md.levels.size()) - 1;
  std::ostringstream o;
  o.setf(std::ios::fixed);
  o.precision(2);
  o << L << " pyramid level" << (L == 1 ? "" : "s") << " above full resolution (top " << top.templ.cols << "x"
    << top.templ.rows << " px, " << top.poses.size() << " poses, " << top.angle_step << " deg apart; chance there "
    << chance << ")";
  if (L < wanted) o << "; " << wanted << " would be unsafe: " << why_fewer;
  if (top.exact_windows)
    o << "; top screen normalised over the care pixels themselves (they fill " << std::setprecision(0)
      << 100.0 * cv::countNonZero(top.mask) / static_cast<double>(top.mask.total()) << " % of the box, their spread is "
      << std::setprecision(2) << top.window_fidelity << " of the box's)";
  if (top.angle_blind) o << "; top level angle-blind: refined from spread angles";
  if (!still_unsafe.empty()) o << "; even so " << still_unsafe;
  md.description = o.str();
}

}  // namespace

MatchModel MatchModel::train(const cv::Mat& templ8u, const cv::Mat& mask8u, const ModelParams& params) {
  validate(templ8u, mask8u, params);
  auto md = std::make_shared<ModelData>();
  md->params = params;
  md->search_method = params.light_normalized ? ScoreMethod::ncc : params.method;
  md->templ = templ8u.clone();
  md->mask = binary_mask(mask8u, templ8u.size());
  if (cv::countNonZero(md->mask) == 0) throw std::invalid_argument("MatchModel::train: the mask has no care pixel");
  const int wanted = params.pyramid_levels > 0 ? params.pyramid_levels : auto_levels(md->templ, md->mask);
  build_levels(*md, wanted);
  // Fewer levels while the top cannot tell the part from chance.
  std::string why;
  double chance = 0;
  for (int L = static_cast<int>(md->levels.size()) - 1; L > 0; --L) {
    const std::string unsafe = unsafe_top(*md, L, chance);
    if (unsafe.empty()) break;
    if (why.empty()) why = unsafe;
    build_levels(*md, L - 1);
  }
  const std::string still = unsafe_top(*md, static_cast<int>(md->levels.size()) - 1, chance);
  prepare_scan_level(md->levels.back(), params, md->bytes);
  md->refine = detail::make_refine_model(md->templ, md->mask, params.scale_max > params.scale_min);
  md->bytes += md->refine.bytes();
  md->care = care_points_of(md->templ, md->mask);
  md->bytes += md->care.bytes();
  md->bytes += md->templ.total() * 2;
  describe(*md, wanted, why, still, chance);
  MatchModel model;
  model.data_ = std::move(md);
  return model;
}

std::size_t MatchModel::memory_bytes() const { return data_ ? data_->bytes : 0; }
cv::Size MatchModel::template_size() const { return data_ ? data_->templ.size() : cv::Size(); }
int MatchModel::pyramid_levels() const { return data_ ? static_cast<int>(data_->levels.size()) - 1 : 0; }
const ModelParams& MatchModel::params() const { return data_->params; }
const std::string& MatchModel::description() const {
  static const std::string none = "no model";
  return data_ ? data_->description : none;
}
const cv::Mat& MatchModel::templ() const { return data_->templ; }
const cv::Mat& MatchModel::mask() const { return data_->mask; }

// ---- Searcher -----------------------------------------------------------------------------------

namespace {

// Centres c in [lo, hi] with every blob side within reach of c: [blob_hi - reach, blob_lo + reach],
// kept only where that is not empty (a blob wider than a part is more than one part).
void within_reach(int& lo, int& len, int blob_lo, int blob_len, int reach) {
  const int a = blob_lo + blob_len - 1 - reach, b = blob_lo + reach;
  if (a > b) return;
  const int l = std::max(lo, a), h = std::min(lo + len - 1, b);
  if (l <= h) lo = l, len = h - l + 1;
}

// The least-squares step from the grid's fit, trusted within what the grid could be off by: two
// pixels and three full-resolution angle steps (a part whose score is flat in angle at the grid's
// poses, a hex nut, settles 1.5-3 degrees from the peak there; refine_pose still refuses a pose
// that correlates worse than the start).
void refine_match(const ModelData& md, const cv::Mat& image8u, const detail::Kernels& k, Match& m) {
  RefinePose p{m.center_px.x, m.center_px.y, m.angle_deg, m.scale};
  const double max_turn = std::max(0.5, 3 * md.levels[0].angle_step);
  if (!detail::refine_pose(md.refine, image8u, p, 2.0, max_turn, k, 30)) return;
  m.center_px = {p.x, p.y};
  // A model searched at one angle (or scale) reports that one: for a part that looks alike at
  // every angle (a washer) the fit's angle is noise.
  if (md.params.angle_max_deg > md.params.angle_min_deg) m.angle_deg = normalize_angle(p.angle_deg);
  if (md.params.scale_max > md.params.scale_min) m.scale = p.scale;
}

// Whether every point of cp, placed by w, lies where a kernel can sample it: x in [0, max_x),
// y in [0, rows - 1). The corners of the points' box decide (the map is affine), with a margin
// for float rounding; a point left of 0 would truncate towards 0, not floor.
bool points_inside(const CarePoints& cp, const float w[6], float max_x, float max_y) {
  constexpr float kMargin = 0.01f;
  for (const float px : {cp.x_min, cp.x_max})
    for (const float py : {cp.y_min, cp.y_max}) {
      const float x = w[0] * px + w[1] * py + w[2], y = w[3] * px + w[4] * py + w[5];
      if (!(x >= kMargin && y >= kMargin && x < max_x - kMargin && y < max_y - kMargin)) return false;
    }
  return true;
}

// The zero-mean correlation of every care pixel of the full-resolution template with the image
// sampled bilinearly at the match's continuous pose; nothing where a care pixel leaves the image.
std::optional<double> care_ncc_at(const ModelData& md, const cv::Mat& image8u, const Match& m, const detail::Kernels& k) {
  const CarePoints& cp = md.care;
  const double c = std::cos(deg2rad(m.angle_deg)) * m.scale, s = std::sin(deg2rad(m.angle_deg)) * m.scale;
  const float w[6] = {static_cast<float>(c), static_cast<float>(s), static_cast<float>(m.center_px.x),
                      static_cast<float>(-s), static_cast<float>(c), static_cast<float>(m.center_px.y)};
  const float cols = static_cast<float>(image8u.cols), rows = static_cast<float>(image8u.rows);
  const detail::Kernels* kernels = &k;
  // The vector kernel reads four bytes of each row; near the right edge the scalar one (two).
  if (!points_inside(cp, w, cols - 3, rows - 1)) {
    for (std::size_t i = 0; i < cp.px.size(); ++i) {
      const float x = w[0] * cp.px[i] + w[1] * cp.py[i] + w[2], y = w[3] * cp.px[i] + w[4] * cp.py[i] + w[5];
      if (!(x >= 0 && y >= 0 && x < cols - 1 && y < rows - 1)) return std::nullopt;
    }
    kernels = &detail::scalar_kernels();
  }
  RefineSums r;
  kernels->refine_sums(cp.points(), w, image8u.data, image8u.step[0], r);
  const double n = static_cast<double>(cp.px.size()), vi = r.vv - r.v * r.v / n;
  if (n < 2 || cp.t_norm2 <= 0 || vi <= 0) return std::nullopt;
  return r.vt / std::sqrt(cp.t_norm2 * vi);
}

// Light-normalised L1 of one full-resolution pose, best over the 3x3 integer positions about the
// match: the window's grey levels are brought to the template's mean and spread
// (I' = mean T + (I - mean I) sd T / sd I) before |I' - T| is summed; similarity as for L1.
double normalized_l1_pose(const SpanTemplate& t, const cv::Mat& image8u, const Match& m) {
  const double n = static_cast<double>(t.n), mt = static_cast<double>(t.st) / n;
  const double sdt = std::sqrt(std::max(0.0, static_cast<double>(t.stt) / n - mt * mt));
  const double at = std::max(t.abs_dev, n);
  const int bx0 = static_cast<int>(std::lround(m.center_px.x - t.cx)), by0 = static_cast<int>(std::lround(m.center_px.y - t.cy));
  double best = 0;
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx) {
      const int bx = bx0 + dx, by = by0 + dy;
      if (bx < 0 || by < 0 || bx + t.box_w > image8u.cols || by + t.box_h > image8u.rows) continue;
      double si = 0, sii = 0;
      for (const detail::Span& sp : t.spans)
        for (int j = 0; j < sp.len; ++j)
          if (t.m[static_cast<std::size_t>(sp.off + j)]) {
            const double v = image8u.at<std::uint8_t>(by + sp.dy, bx + sp.dx + j);
            si += v, sii += v * v;
          }
      const double mi = si / n, sdi = std::sqrt(std::max(0.0, sii / n - mi * mi));
      const double g = sdi > 0 ? sdt / sdi : 0.0;
      double l1 = 0;
      for (const detail::Span& sp : t.spans)
        for (int j = 0; j < sp.len; ++j)
          if (t.m[static_cast<std::size_t>(sp.off + j)]) {
            const double v = image8u.at<std::uint8_t>(by + sp.dy, bx + sp.dx + j);
            l1 += std::abs(mt + (v - mi) * g - t.t[static_cast<std::size_t>(sp.off + j)]);
          }
      best = std::max(best, std::clamp(1.0 - std::pow(l1 / at, 2) / 2.0, 0.0, 1.0));
    }
  return best;
}

// ... over the nearest full-resolution angle and its two neighbours.
double normalized_l1_at(const ModelData& md, const cv::Mat& image8u, const Match& m) {
  const Level& lv = md.levels[0];
  const int a0 = angle_index(lv, m.angle_deg), s0 = scale_index(lv, m.scale);
  double best = 0;
  for (int d = -1; d <= 1; ++d) {
    const int a = angle_step_index(lv, a0, d);
    if (a >= 0) best = std::max(best, normalized_l1_pose(lv.poses[static_cast<std::size_t>(pose_of(lv, a, s0))], image8u, m));
  }
  return best;
}

}  // namespace

cv::Rect search_window(const cv::Rect& blob, const MatchModel& model, cv::Size image) {
  const cv::Size templ = model.template_size();
  const int mx = templ.width / 4 + 2;
  const int my = templ.height / 4 + 2;
  cv::Rect roi(blob.x - mx, blob.y - my, blob.width + 2 * mx, blob.height + 2 * my);
  // Each side of the blob touches a pixel of the part, and the whole part lies inside the template's
  // box at the match, whatever its angle: the centre is within the box's half-diagonal (times the
  // largest scale, plus slack for the detector's box) of every side. For a whole part this pins the
  // centre far tighter than the grown blob; a cut-short blob leaves it correspondingly wider.
  const double scale = model.empty() ? 1.0 : model.params().scale_max;
  const int slack = std::max(8, std::max(templ.width, templ.height) / 8);
  const int reach = static_cast<int>(std::ceil(0.5 * std::hypot(templ.width, templ.height) * scale)) + slack;
  within_reach(roi.x, roi.width, blob.x, blob.width, reach);
  within_reach(roi.y, roi.height, blob.y, blob.height, reach);
  return roi & cv::Rect(0, 0, image.width, image.height);
}

Searcher::Searcher() : s_(std::make_unique<detail::SearchScratch>()) {}
Searcher::~Searcher() = default;
Searcher::Searcher(Searcher&&) noexcept = default;
Searcher& Searcher::operator=(Searcher&&) noexcept = default;
const SearchStats& Searcher::last_stats() const { return s_->stats; }

std::vector<Match> Searcher::find(const MatchModel& model, const cv::Mat& image8u, const SearchParams& params) {
  std::vector<Match> out;
  find(model, image8u, params, out);
  return out;
}

void Searcher::find(const MatchModel& model, const cv::Mat& image8u, const SearchParams& params,
                    std::vector<Match>& out) {
  out.clear();
  SearchScratch& s = *s_;
  s.stats = SearchStats{};
  s.params = params;
  s.k = &detail::best_kernels();
  if (model.empty() || image8u.empty()) return;
  CV_Assert(image8u.type() == CV_8UC1);
  const ModelData& md = model.data();

  // Searched region: the ROI grown by the largest pose box so parts centred near its edge fit.
  const cv::Rect full(0, 0, image8u.cols, image8u.rows);
  const cv::Rect roi = params.roi.area() > 0 ? (params.roi & full) : full;
  if (roi.area() == 0) return;
  const int L = static_cast<int>(md.levels.size()) - 1;
  const int density = screen_density(md.levels.back(), L, roi);
  s.stats.screen_density = density;
  const int grow = md.levels[0].max_box / 2 + 2;
  const cv::Rect region = cv::Rect(roi.x - grow, roi.y - grow, roi.width + 2 * grow, roi.height + 2 * grow) & full;

  s.pyr.resize(static_cast<std::size_t>(L + 1));
  s.pyr[0] = image8u(region);
  for (int l = 1; l <= L; ++l)
    detail::pyr_down(s.pyr[static_cast<std::size_t>(l - 1)], s.pyr[static_cast<std::size_t>(l)], s.pyr_rows);
  const Level& top = md.levels[static_cast<std::size_t>(L)];

  const double f = std::ldexp(1.0, -L);
  const cv::Rect2d centre_roi((roi.x - region.x) * f - 1, (roi.y - region.y) * f - 1, roi.width * f + 2, roi.height * f + 2);
  Scorer sc{md, s};
  scan_top(sc, L, density, centre_roi);

  if (top.angle_blind && L > 0) add_angle_seeds(top, md.params, s);
  else add_alternate_angles(sc, L, static_cast<std::size_t>(4 * std::max(1, params.max_matches) + 8));

  s.found.clear();
  s.reached.resize(md.levels.size());
  for (auto& r : s.reached) r.clear();
  s.peaks.reserve(64);  // refine_level keeps pointers into it while it grows
  s.bar = params.min_score;
  const cv::Size ts = md.templ.size();
  for (const Candidate& top_c : s.top) {
    if (sc.budget_spent()) {
      s.stats.budget_exhausted = true;
      break;
    }
    Candidate c = top_c;
    bool alive = true;
    for (int l = L - 1; l >= 0 && alive; --l) {
      alive = refine_level(sc, l, c, predict_centre(md, l, c), l == L - 1 ? 2 : 1);
      alive = alive && first_to_reach(s, l, c);
    }
    // Without a pyramid the scan was at full resolution: refine in place for the subpixel fit.
    if (L == 0) alive = refine_level(sc, 0, c, cv::Point2d(c.x, c.y), 1);
    if (!alive) continue;
    Match m;
    m.center_px = cv::Point2d(c.x + region.x, c.y + region.y);
    m.angle_deg = normalize_angle(c.angle);
    m.scale = c.scale;
    m.score = c.score;
    if (c.score < params.min_score || !roi.contains(cv::Point(static_cast<int>(std::lround(m.center_px.x)),
                                                              static_cast<int>(std::lround(m.center_px.y)))))
      continue;
    if (params.subpixel == SearchParams::Subpixel::least_squares) refine_match(md, image8u, *s.k, m);
    if (params.accept && !params.accept(m)) continue;
    // What decides between overlapping matches: the correlation measured at the pose reported, not
    // the grid's peak extrapolated by parabolas (which overshot 1.0 on a hex nut and ranked a pose
    // 3 degrees off above one 1.5 degrees off).
    const std::optional<double> fit = care_ncc_at(md, image8u, m, *s.k);
    m.fit_score = fit ? *fit : c.peak;
    s.found.push_back(m);
    raise_bar(s, ts);
  }
  suppress(s.found, params, ts, static_cast<std::size_t>(std::max(1, params.max_matches)), out);
  if (md.params.light_normalized && md.params.method == ScoreMethod::l1)
    for (Match& m : out) m.score = normalized_l1_at(md, image8u, m);
}

// ---- score maps ---------------------------------------------------------------------------------

namespace {

cv::Mat map_of(const cv::Mat& image8u, const cv::Mat& templ8u, const cv::Mat& mask8u, ScoreMethod method,
               bool as_similarity) {
  CV_Assert(image8u.type() == CV_8UC1 && templ8u.type() == CV_8UC1);
  CV_Assert(templ8u.cols <= image8u.cols && templ8u.rows <= image8u.rows);
  SpanTemplate t;
  detail::make_span_template(templ8u, mask8u, 0.0, 1.0, t);
  CV_Assert(t.box_w == templ8u.cols && t.box_h == templ8u.rows);
  const detail::Kernels& k = detail::best_kernels();
  cv::Mat out(image8u.rows - t.box_h + 1, image8u.cols - t.box_w + 1, CV_64F);
  for (int y = 0; y < out.rows; ++y)
    for (int x = 0; x < out.cols; ++x) {
      const std::uint8_t* p = image8u.ptr<std::uint8_t>(y) + x;
      Sums sums;
      std::int64_t sad = 0;
      if (method == ScoreMethod::l1) sad = k.sad(t, p, image8u.step[0]);
      else k.sums(t, p, image8u.step[0], sums);
      out.at<double>(y, x) = as_similarity ? detail::similarity(method, t, sums, sad) : detail::raw_score(method, t, sums, sad);
    }
  return out;
}

}  // namespace

cv::Mat score_map(const cv::Mat& image8u, const cv::Mat& templ8u, const cv::Mat& mask8u, ScoreMethod method) {
  return map_of(image8u, templ8u, mask8u, method, false);
}

cv::Mat similarity_map(const cv::Mat& image8u, const cv::Mat& templ8u, const cv::Mat& mask8u, ScoreMethod method) {
  return map_of(image8u, templ8u, mask8u, method, true);
}

}  // namespace cell::vision
