// Template matching: locate a trained part in a frame by L1, L2 or zero-mean NCC.
//
// Pure: no I/O, no clock, no threads, no logging. A MatchModel is trained once when a recipe loads
// (template pyramid, rotated/scaled copies, their sums); a Searcher owns scratch buffers so that a
// warm search over same-sized frames allocates nothing.
//
// Conventions
// - Images and templates are CV_8UC1. A mask is CV_8UC1 of the template's size, 255 = care (the
//   part), 0 = don't care (e.g. the belt around a round gear); empty = every pixel cares.
// - Angles are degrees, counter-clockwise positive in image coordinates, exactly as
//   cv::getRotationMatrix2D uses them. A Match's angle is the rotation that maps the template onto
//   the part in the image; its scale multiplies the template's size.
// - Positions are pixel coordinates, pixel centres at integers. The template's centre is
//   ((w-1)/2, (h-1)/2); Match::center_px is where that point lies in the image.
//
// Raw scores (sums over the care pixels p of the template, I = image window, T = template, N =
// number of care pixels):
//   L1  = sum |I(p) - T(p)|                (sum of absolute differences)
//   L2  = sum (I(p) - T(p))^2              (sum of squared differences, computed exactly in
//                                           integers, so never negative by rounding)
//   NCC = sum (I-mean I)(T-mean T) / sqrt(sum (I-mean I)^2 * sum (T-mean T)^2)
//         means taken over the care pixels only (zero-mean normalised cross-correlation).
// Similarities (what min_score compares against; higher is better, 1 = identical):
//   NCC: the correlation itself, in [-1, 1]. A flat window or a flat template (zero variance over
//        the care pixels) has no defined correlation and scores 0 (OpenCV scores a flat template 1;
//        we do not, so a featureless template can never pass a positive min_score).
//   L2:  clamp(1 - L2 / (2 * VT), 0, 1), VT = max(sum (T - mean T)^2, N). For a window with the
//        template's mean and contrast this equals the NCC r, so min_score means the same thing.
//   L1:  clamp(1 - (L1 / AT)^2 / 2, 0, 1), AT = max(sum |T - mean T|, N). For Gaussian-like
//        differences this also approximates r.
//   The floors at N (one grey level per pixel) make a flat template well defined for L1/L2: an
//   identical window scores 1 and the score falls to 0 by ~1.4 grey levels of mean difference
//   (L2: ~1.4 rms). L1 and L2 are not gain invariant; NCC is.
//
// Search (details in match.cpp): a Gaussian pyramid up to a top of ~16 px; angle step
// atan(2 / size) per level (at most 1 degree at full resolution), scale step 2 / size. At the top
// every pose is screened at every position by a correlation (zero-mean int8 template, exact integer
// numerator, window variance from integral images over an axis-aligned window; also for L1/L2
// models; over a sparse subset of the pixels where the window is small enough for that), then
// each candidate is refined level by level on the 3 nearest poses with the model's own score, and
// the full-resolution peak is fitted by log-parabolas in x, y and angle (and scale). Once
// max_matches matches are found, later candidates are held to the weakest of them. A top level
// that cannot tell angles apart (a gear whose teeth blur away) seeds refinement from spread angles.
// Each match found is then aligned by least squares (Gauss-Newton on the full-resolution
// template's strongest-gradient pixels, gain and offset eliminated; see src/refine.hpp): the grid
// fit is good to about 0.1 px / 0.2 deg, the least-squares pose to about 0.02 px / 0.05 deg; and
// overlapping matches are decided by the correlation the care pixels measure at that pose.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace cell::vision {

enum class ScoreMethod { l1, l2, ncc };

// Raw score maps of `templ` at every position where it fits inside `image` (like
// cv::matchTemplate: (W-w+1) x (H-h+1), CV_64F, entry (y, x) = template's top-left at (x, y)).
// Exact (integer sums); used by tests, tools and as the reference for the search kernels.
cv::Mat score_map(const cv::Mat& image8u, const cv::Mat& templ8u, const cv::Mat& mask8u,
                  ScoreMethod method);
// The same positions as similarities (see the header comment).
cv::Mat similarity_map(const cv::Mat& image8u, const cv::Mat& templ8u, const cv::Mat& mask8u,
                       ScoreMethod method);

struct ModelParams {
  ScoreMethod method = ScoreMethod::ncc;
  double angle_min_deg = -180;  // a range of 360 or more is a full turn
  double angle_max_deg = 180;
  double scale_min = 1;  // scale range; 1..1 = no scale search
  double scale_max = 1;
  int pyramid_levels = 0;  // number of levels above full resolution; 0 = auto (top ~16 px, textured)
  // L1/L2 with gain and offset normalised: each window's grey levels are first brought to the
  // template's mean and spread, I' = mean T + (I - mean I) sd T / sd I, then summed as above.
  // For L2 that is exactly 2 VT (1 - r), so its similarity is the NCC r and it is searched as NCC;
  // L1 is searched by NCC too and its match scored by the normalised L1 at the best grid pose.
  bool light_normalized = false;
};

namespace detail {
struct ModelData;
}

class MatchModel {
 public:
  MatchModel() = default;  // empty: search finds nothing; use train()
  // Builds everything a search needs. Throws std::invalid_argument for a template that is not
  // CV_8UC1, smaller than 8x8, a mask of the wrong size/type, an empty care area or bad ranges.
  static MatchModel train(const cv::Mat& templ8u, const cv::Mat& mask8u, const ModelParams& params);

  bool empty() const { return !data_; }
  std::size_t memory_bytes() const;
  cv::Size template_size() const;
  int pyramid_levels() const;  // levels above full resolution actually used
  const ModelParams& params() const;
  // The levels and the search's safety choices in words (fewer levels than asked where the top
  // would rank chance above the part, the screen normalised over the care pixels where the box
  // misrepresents them): for teach's summary and `cell recipe show`.
  const std::string& description() const;
  const cv::Mat& templ() const;  // the training template (CV_8UC1)
  const cv::Mat& mask() const;   // the care mask (CV_8UC1, 0/255; all 255 if none was given)

  // Internal representation, shared by copies (a model is immutable once trained).
  const detail::ModelData& data() const { return *data_; }

 private:
  std::shared_ptr<const detail::ModelData> data_;
};

struct Match;

struct SearchParams {
  cv::Rect roi;             // empty = whole image; the part's centre must lie inside it
  double min_score = 0.5;   // similarity threshold (see the header comment)
  int max_matches = 1;
  double max_overlap = 0.5; // two matches overlap when their rotated boxes' IoU exceeds this
  // Work budget in template-pixel comparisons (one care pixel of a template compared with one
  // image pixel); 0 = unlimited. When spent, the search stops refining further candidates and
  // returns what it has found so far (SearchStats::budget_exhausted).
  std::int64_t work_budget = 0;
  // How the returned pose is made sub-pixel: the grid's parabola fit alone (interpolation), or that
  // fit then aligned by least squares (least_squares; a few microseconds per match).
  enum class Subpixel { interpolation, least_squares };
  Subpixel subpixel = Subpixel::least_squares;
  // The caller's test of a found pose (after the sub-pixel step); empty = every pose. A pose that
  // fails it is not reported, and the search goes on to the next candidate as for one whose centre
  // leaves the roi. A pose is scored wherever its care pixels lie in the image, and what the caller
  // needs in the frame may reach further (a part's rim that teach made don't-care).
  std::function<bool(const Match&)> accept;
};

// The window of centres to search for a part whose detector blob is `blob` (image px), for
// SearchParams::roi: the blob grown by a quarter of the template (+2 px) on each side, so a part
// whose blob is cut short (a short shot, a dark label) is still searched whole; narrowed, on each
// axis where the blob is no wider than one part, to the centres from which the template's box
// (turned any way, at the largest scale, plus max(8 px, template / 8) for the detector's box) still
// reaches every side of the blob; clipped to the image.
cv::Rect search_window(const cv::Rect& blob, const MatchModel& model, cv::Size image);

struct Match {
  cv::Point2d center_px;  // template centre in the image, subpixel
  double angle_deg = 0;   // rotation template -> image, refined (subpixel)
  double scale = 1;
  // Similarity of the best grid pose (a trained rotation at an integer position) next to the
  // refined one, as defined above: what min_score and the suppression compare.
  double score = 0;
  // The zero-mean correlation of the care pixels measured at the reported (sub-pixel) pose (else,
  // near the image's edge, the grid's peak fitted over position and angle): which of two overlapping matches
  // the search keeps (a symmetric part's phases tie at the grid).
  double fit_score = 0;
};

struct SearchStats {
  std::int64_t work = 0;          // template-pixel comparisons spent
  int top_candidates = 0;         // candidates kept at the top pyramid level
  int screen_density = 0;         // the top-level screen used every (1 << this)-th quad of pixels
  bool budget_exhausted = false;
};

namespace detail {
struct SearchScratch;
}

// Owns scratch buffers; not thread-safe (one Searcher per thread). Matches are sorted by score.
class Searcher {
 public:
  Searcher();
  ~Searcher();
  Searcher(Searcher&&) noexcept;
  Searcher& operator=(Searcher&&) noexcept;
  Searcher(const Searcher&) = delete;
  Searcher& operator=(const Searcher&) = delete;

  std::vector<Match> find(const MatchModel& model, const cv::Mat& image8u, const SearchParams& params);
  // Allocation-free form once warm: fills `out` (cleared first; keep it between calls).
  void find(const MatchModel& model, const cv::Mat& image8u, const SearchParams& params,
            std::vector<Match>& out);
  const SearchStats& last_stats() const;

 private:
  std::unique_ptr<detail::SearchScratch> s_;
};

}  // namespace cell::vision
