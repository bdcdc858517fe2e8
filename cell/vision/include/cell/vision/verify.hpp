// Golden-template verification of a located part: pixel-by-pixel comparison of the aligned part
// with the trained template, after a gain/offset fit, reporting defect regions and the part's size.
//
// Pure: no I/O, no clock. Units: pixels of the image; the caller converts with its px_per_mm
// (area_mm2 = area_px / px_per_mm^2).
//
// How a pixel is judged (template coordinates, care pixels of the model's mask, eroded by
// `edge_margin_px` so the part's outline against the belt is not judged on sampling alone):
//   1. The image is resampled into the template frame at the match's pose (bilinear): A(p).
//   2. Gain and offset are fitted by least squares over the care pixels: T'(p) = gain*T(p)+offset.
//   3. Edge-fair deviation: d(p) = max(0, A(p) - max3x3 T'(p), min3x3 T'(p) - A(p)), i.e. the
//      distance from A(p) to the range the fitted template takes within one pixel of p, so a
//      sub-pixel misalignment across an edge costs nothing.
//   4. A pixel is defective when d(p) > tolerance(p), tolerance = defect_threshold, or, when a
//      learned tolerance map is given, max(defect_threshold, learned(p)).
//   5. Defective pixels are grouped 8-connected; groups of at least min_defect_area_px are reported.
// Through-holes (an optional belt mask: where every taught good showed the belt): each hole's
// pixels of A must look like the belt, not like the part. The belt's level is the median of A over
// the mask's belt around the part, the part's the median of A over the care pixels, both at this
// pose in this image (so gain, offset and vignetting move them together); a hole pixel is covered
// when it lies nearer the part's level than the belt's (past half the contrast), and a hole is
// covered when more than `max_hole_covered` of its pixels are. Below kMinHoleContrast gray levels
// of contrast nothing is told from anything: the holes are not judged.
#pragma once

#include <memory>
#include <vector>

#include <opencv2/core.hpp>

#include "cell/vision/match.hpp"

namespace cell::vision {

struct VerifyParams {
  double defect_threshold = 40;    // grey levels, after the gain/offset fit
  double min_defect_area_px = 20;  // smaller groups are noise
  int edge_margin_px = 1;          // care mask erosion, template px
  cv::Mat learned_tolerance;       // optional CV_32F template-sized map from learn_tolerance()
  // Optional CV_8U template-sized mask of the pixels judged for defects (the gain/offset fit and the
  // score keep the model's mask). Empty: the model's mask.
  cv::Mat judged_mask;
  // Optional CV_8U template-sized belt mask: 255 = a through-hole, 128 = belt around the part.
  cv::Mat belt_mask;
  double max_hole_covered = 0.25;  // share of a hole's pixels that may look like the part
};

constexpr double kMinHoleContrast = 15.0;  // gray levels between the part and the belt

struct CoveredHole {
  cv::Rect box_px;             // axis-aligned box in image pixels
  double covered_share = 0;    // of the hole's pixels, those that look like the part
};

struct DefectRegion {
  cv::Rect box_px;       // axis-aligned box in image pixels
  double area_px = 0;    // defective pixels (template px scaled by the match's scale squared)
  double max_deviation = 0;  // grey levels
  cv::Point2d centroid_px;
};

struct Verification {
  std::vector<DefectRegion> defects;
  double size_along_px = 0;   // part extent along the template's x axis, image px
  double size_across_px = 0;  // part extent along the template's y axis, image px
  double gain = 1, offset = 0;
  double score = 0;           // NCC of the aligned part with the template over the care pixels
  std::vector<CoveredHole> covered_holes;  // through-holes the part covers (see belt_mask)
  bool ok() const { return defects.empty(); }
};

// Verification prepared once for a model and its parameters: the eroded care masks and the
// template's local range are fixed per recipe, so an inspector builds one when the recipe loads.
// Immutable once built; copies share the prepared state.
class Verifier {
 public:
  struct Prepared;
  Verifier() = default;
  // Throws std::invalid_argument for an empty model, and fails an assertion for a learned
  // tolerance or judged mask of the wrong type or size.
  Verifier(const MatchModel& model, const VerifyParams& params);
  bool empty() const { return !prepared_; }
  Verification verify(const cv::Mat& image8u, const Match& match) const;
  const Prepared& prepared() const { return *prepared_; }

 private:
  std::shared_ptr<const Prepared> prepared_;
};

// One-off form: prepares a Verifier for this call.
Verification verify(const MatchModel& model, const cv::Mat& image8u, const Match& match,
                    const VerifyParams& params);

// The care mask with its small enclosed holes (at most `max_hole_px` pixels) made care again: the
// pixels to judge for defects. A teach makes pixels that varied among the good samples don't-care,
// which is right for the score, but a small hole inside the part hides a defect over it, and the
// matcher prefers the pose that puts a defect there (a missing gear tooth over a hole).
cv::Mat with_small_holes_filled(const cv::Mat& care, double max_hole_px);

struct GoodSample {
  cv::Mat image8u;
  Match match;
};

// Per-pixel tolerance learned from good parts: for each template pixel, the largest edge-fair
// deviation seen over the samples, times `safety` plus `margin` grey levels, smoothed over 3x3 so
// a tolerance learned at one sub-pixel phase covers its neighbours. CV_32F, template-sized.
cv::Mat learn_tolerance(const MatchModel& model, const std::vector<GoodSample>& samples,
                        double safety = 1.5, double margin = 5);

}  // namespace cell::vision
