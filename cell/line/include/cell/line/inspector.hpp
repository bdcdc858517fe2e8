#pragma once
// One recipe's inspection of one detected part: locate it by template matching around the blob,
// verify it against the golden template, check its size, and decide. The matching model is built
// once, when the recipe is loaded, never per frame.
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "calibration/belt_frame.hpp"
#include "cell/line/verdict.hpp"
#include "cell/vision/match.hpp"
#include "cell/vision/verify.hpp"
#include "recipes/recipe.hpp"

namespace cell::line {

// The matcher's score for a recipe's method.
vision::ScoreMethod to_score_method(recipes::MatchMethod m);

// The pixels judged for defects: the recipe's care mask with its small holes (up to four minimum
// defect areas) made care again, so a defect cannot hide in one. Teach and inspection use this
// one rule, so the thresholds teach sets hold on the line.
cv::Mat judged_mask(const vision::MatchModel& model, double min_defect_area_px);

struct DefectMm {
  cv::Rect box_px;
  double area_mm2 = 0.0;
};

struct Inspection {
  Verdict verdict;
  bool located = false;
  double score = 0.0;         // the match's similarity (recipe method)
  cv::Point2d center_px;      // the part's point: the recipe's origin at the located pose, subpixel
  cv::Rect2d outline_px;      // the box of the part's outline at the located pose (image px)
  // The centre x of the part's last pixel downstream (image px): the reject arm's aim. From an
  // edge caliper on the image, else from the outline at the located pose.
  std::optional<double> lead_x_px;
  double angle_deg = 0.0;
  double size_along_mm = 0.0;
  double size_across_mm = 0.0;
  std::vector<DefectMm> defects;
  std::vector<cv::Rect> covered_holes_px;  // through-holes the part covers (image px boxes)
};

// How far the caliper may look for where a part ends downstream (image columns), beyond the blob
// the detector saw: a blob shorter than the part (a label-less can's bare end fades into the belt)
// does not end where the part does.
struct EdgeReach {
  // The part may end as far as this column (its blob's upstream end plus the longest part).
  std::optional<int> part_may_end_x_px;
  // The next part downstream starts here: the caliper's belt must lie before it.
  std::optional<int> next_part_x_px;
};

class Inspector {
 public:
  Inspector(const recipes::Recipe& recipe, calibration::BeltFrame frame);

  // Inspects the part detected in `blob_px` of `image`.
  Inspection inspect(const cv::Mat& image, const cv::Rect& blob_px, const EdgeReach& reach = {});
  // Finds and inspects every part in the whole image (at most `max_parts`), best first.
  std::vector<Inspection> inspect_all(const cv::Mat& image, int max_parts);

  // Where the part detected in `blob_px` ends downstream (the centre x of its last pixel, image
  // px), by the same edge caliper the inspection aims with, without inspecting it: the aim of a
  // part that leaves unjudged. Nothing when the part's end is not in view with belt beyond it.
  std::optional<double> leading_edge_px(const cv::Mat& image, const cv::Rect& blob_px,
                                        const EdgeReach& reach = {}) const;

  // The located part lies wholly in `image`, by what its pose may be off: a view the image cuts
  // (the blob inside it, but short of the part) is to be judged, and aimed at, on a later view.
  bool wholly_in_view(const Inspection& in, cv::Size image) const;

  const recipes::Recipe& recipe() const { return recipe_; }

 private:
  Verdict decide(const Inspection& in) const;
  void place_outline(const vision::Match& m, Inspection& in) const;
  // The recipe's origin (template px from its centre) at the match's pose, image px.
  cv::Point2d part_point(const vision::Match& m) const;
  Inspection judge(const cv::Mat& image, const vision::Match& m);
  // The reject arm's aim: where the part detected in `blob_px` ends downstream.
  void aim(const cv::Mat& image, const cv::Rect& blob_px, const EdgeReach& reach, Inspection& in) const;
  // The caliper both use: from the blob's middle to just past where the part may end (the blob's
  // end, the located outline's, the reach's), refusing a window whose belt the image cuts off, and
  // optionally one the image cuts short at all.
  std::optional<double> caliper_lead_x_px(const cv::Mat& image, const cv::Rect& blob_px,
                                          std::optional<double> outline_lead_x_px, const EdgeReach& reach,
                                          bool whole_window_only, bool grow_to_belt) const;

  recipes::Recipe recipe_;
  calibration::BeltFrame frame_;
  vision::MatchModel model_;
  vision::Searcher searcher_;
  vision::VerifyParams verify_params_;
  vision::Verifier verifier_;  // prepared from model_ and verify_params_ when the recipe loads
  std::vector<vision::Match> matches_;
  std::vector<cv::Point2d> outline_;  // the template part's convex outline, from the template centre
};

}  // namespace cell::line
