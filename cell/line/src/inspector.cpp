#include "cell/line/inspector.hpp"

#include <opencv2/imgproc.hpp>

#include "cell/vision/caliper.hpp"

#include <algorithm>
#include <cmath>

namespace cell::line {
namespace {

vision::MatchModel train(const recipes::Recipe& r) {
  vision::ModelParams p;
  p.method = to_score_method(r.method);
  p.angle_min_deg = r.angle_min_deg;
  p.angle_max_deg = r.angle_max_deg;
  p.scale_min = r.scale_min;
  p.scale_max = r.scale_max;
  p.pyramid_levels = r.pyramid_levels;
  p.light_normalized = r.light_normalized;
  return vision::MatchModel::train(r.template_image, r.template_mask, p);
}

// The part's convex outline in the template, relative to the template centre. Where the part ends
// is read from the template image itself (every pixel that stands out of the belt seen on the
// template's border, bright or dark), so the reject arm aims at the part's real edge whatever
// point of the part the template happens to be centred on.
std::vector<cv::Point2d> part_outline(const cv::Mat& templ) {
  std::vector<cv::Point2d> out;
  if (templ.rows < 8 || templ.cols < 8) return out;
  // Smoothed, so the step can sit just above the belt's own variation: a part's shaded side (a
  // cylinder's limb, a few gray levels off the belt) still counts as part.
  cv::Mat smooth;
  cv::blur(templ, smooth, cv::Size(3, 3));
  std::vector<std::uint8_t> border;
  for (int y = 2; y < smooth.rows - 2; ++y) {
    for (int x = 2; x < smooth.cols - 2; ++x) {
      if (x < 4 || y < 4 || x >= smooth.cols - 4 || y >= smooth.rows - 4) border.push_back(smooth.at<std::uint8_t>(y, x));
    }
  }
  auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  const double belt = median({border.begin(), border.end()});
  std::vector<double> spread;
  for (std::uint8_t b : border) spread.push_back(std::abs(b - belt));
  const double sigma = 1.4826 * median(spread);
  const double step = std::max(3.0, 4.0 * sigma);
  cv::Mat diff;
  cv::absdiff(smooth, cv::Scalar(belt), diff);
  cv::Mat fg = diff > step;
  cv::morphologyEx(fg, fg, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)));
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(fg, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
  if (contours.empty()) return out;
  const auto largest = std::max_element(contours.begin(), contours.end(), [](const auto& a, const auto& b) {
    return cv::contourArea(a) < cv::contourArea(b);
  });
  std::vector<cv::Point> hull;
  cv::convexHull(*largest, hull);
  const cv::Point2d c((templ.cols - 1) / 2.0, (templ.rows - 1) / 2.0);
  for (const cv::Point& p : hull) out.emplace_back(p.x - c.x, p.y - c.y);
  return out;
}

// Whether the outline's box lies in an image of `size`, with `slack_px` to spare along the belt.
bool outline_in_frame(const cv::Rect2d& o, cv::Size image, double slack_px) {
  return o.x - slack_px >= 0 && o.y >= 0 && o.x + o.width + slack_px <= image.width && o.y + o.height <= image.height;
}

}  // namespace

// What the pose of a part that matches poorly (its print missing or wrong) may be off along the
// belt, mm: the caliper looks this far past the located outline's end.
constexpr double kPoorPoseSlackMm = 4.0;

vision::ScoreMethod to_score_method(recipes::MatchMethod m) {
  switch (m) {
    case recipes::MatchMethod::l1: return vision::ScoreMethod::l1;
    case recipes::MatchMethod::l2: return vision::ScoreMethod::l2;
    case recipes::MatchMethod::ncc: return vision::ScoreMethod::ncc;
  }
  return vision::ScoreMethod::ncc;
}

cv::Mat judged_mask(const vision::MatchModel& model, double min_defect_area_px) {
  return vision::with_small_holes_filled(model.mask(), 4.0 * min_defect_area_px);
}

const char* to_string(Reason r) {
  switch (r) {
    case Reason::none: return "none";
    case Reason::no_match: return "no_match";
    case Reason::low_score: return "low_score";
    case Reason::defect: return "defect";
    case Reason::size: return "size";
    case Reason::not_inspected: return "not_inspected";
    case Reason::missing_hole: return "missing_hole";
  }
  return "unknown";
}

Inspector::Inspector(const recipes::Recipe& recipe, calibration::BeltFrame frame)
    : recipe_(recipe), frame_(frame), model_(train(recipe)), outline_(part_outline(recipe.template_image)) {
  verify_params_.defect_threshold = recipe.defect_threshold;
  verify_params_.min_defect_area_px = recipe.min_defect_area_mm2 * frame.px_per_mm * frame.px_per_mm;
  verify_params_.judged_mask = judged_mask(model_, verify_params_.min_defect_area_px);
  verify_params_.belt_mask = recipe.template_belt;
  verifier_ = vision::Verifier(model_, verify_params_);
}

Inspection Inspector::inspect(const cv::Mat& image, const cv::Rect& blob_px, const EdgeReach& reach) {
  Inspection in;
  vision::SearchParams sp;
  // The part's centre lies inside its blob; search a little wider for a cut-short blob.
  sp.roi = vision::search_window(blob_px, model_, image.size());
  // Candidates well below the recipe's score are still located, so a damaged part is reported
  // as low_score (with its position) rather than no_match.
  sp.min_score = std::min(recipe_.min_score, 0.3);
  sp.max_matches = 1;
  // A pose is scored wherever its care pixels lie in the image, and the part's outline reaches
  // further (teach makes a can's seam and rim don't-care): only a pose whose outline lies in the
  // frame is taken. A part that matches equally poorly all along a line (a can without its label,
  // along its axis, across the belt) was otherwise located where its ends left the frame's side,
  // which no later frame changes: never wholly in view, it left unjudged.
  sp.accept = [this, size = image.size()](const vision::Match& m) {
    Inspection placed;
    place_outline(m, placed);
    return outline_in_frame(placed.outline_px, size, 0.0);
  };
  searcher_.find(model_, image, sp, matches_);
  if (!matches_.empty()) {
    in = judge(image, matches_.front());
  } else {
    in.verdict = decide(in);
  }
  aim(image, blob_px, reach, in);
  return in;
}

void Inspector::aim(const cv::Mat& image, const cv::Rect& blob_px, const EdgeReach& reach, Inspection& in) const {
  // The edge the image shows wins over the located outline's: the template may stop short of a side
  // that fades into the belt (a cylinder's shaded limb), the outline holds material a defective
  // part lacks (a gear's missing front tooth), and a part that matches poorly (its print missing
  // or wrong) may be located at a wrong angle, which swings the outline's leading corner by
  // millimetres.
  // The located outline bounds where the part ends; only an unlocated part is searched as far as
  // the longest part could reach.
  EdgeReach bounded = reach;
  if (in.located) bounded.part_may_end_x_px.reset();
  // A well matched pose's outline bounds the part: the window past it ends on belt. Only without
  // one does the window grow until it does (see caliper_lead_x_px).
  const bool well_located = in.located && in.score >= recipe_.min_score;
  if (const auto seen = caliper_lead_x_px(image, blob_px, in.lead_x_px, bounded, false, !well_located)) in.lead_x_px = *seen;
}

std::optional<double> Inspector::leading_edge_px(const cv::Mat& image, const cv::Rect& blob_px,
                                                 const EdgeReach& reach) const {
  return caliper_lead_x_px(image, blob_px, std::nullopt, reach, true, true);
}

std::optional<double> Inspector::caliper_lead_x_px(const cv::Mat& image, const cv::Rect& blob_px,
                                                   std::optional<double> outline_lead_x_px, const EdgeReach& reach,
                                                   bool whole_window_only, bool grow_to_belt) const {
  // From the blob's middle to past the part's end (the blob's, or the outline's or the reach's where
  // the blob is cut short) by what a poor pose may be off (4 mm), plus the belt the caliper reads
  // its level from; no further, or the next part on the belt would be read as belt.
  vision::CaliperParams p;
  p.min_rows = std::max(p.min_rows, blob_px.height / 20);
  const int beyond = static_cast<int>(std::ceil(kPoorPoseSlackMm * frame_.px_per_mm)) + 2 + p.belt_columns;
  const int x0 = blob_px.x + blob_px.width / 2;
  int end = blob_px.x + blob_px.width;
  if (outline_lead_x_px) end = std::max(end, static_cast<int>(std::ceil(*outline_lead_x_px)) + 1);
  if (reach.part_may_end_x_px) end = std::max(end, *reach.part_may_end_x_px + 1);
  // The caliper's belt is the window's last columns: where the part may still be, they are part,
  // and the edge it finds is one inside the part (the image cuts the part, or its belt, short).
  if (end + 2 + p.belt_columns > image.cols) return std::nullopt;
  int window_end = end + beyond;
  if (reach.next_part_x_px) window_end = std::min(window_end, *reach.next_part_x_px);
  if (window_end < end + 2 + p.belt_columns) return std::nullopt;  // no belt before the next part
  // A window the image cuts short downstream may end on the part, not on belt.
  if (whole_window_only && window_end > image.cols) return std::nullopt;
  auto edge_before = [&](int window_end_x) {
    return vision::last_part_column(image, cv::Rect(x0, blob_px.y, window_end_x - x0, blob_px.height), p);
  };
  auto edge = edge_before(window_end);
  // The window must end on belt, and nothing above makes sure that it does: where the blob and a
  // poor pose both stop short of the part's end (a wrong print matched at a wrong angle, a shaded
  // limb the detector took for belt), its last columns are part, the caliper reads the part as the
  // belt, and the edge it finds lies millimetres inside the part. So the window grows by the slack,
  // as long as the edge moves out with it, within the image, before the next part, and no further
  // than the longest part (at any angle) reaches from its blob.
  const double longest_px = (std::hypot(recipe_.size_x_mm, recipe_.size_y_mm) + recipe_.size_tolerance_mm) * frame_.px_per_mm;
  const int limit = std::min({image.cols, reach.next_part_x_px.value_or(image.cols),
                              blob_px.x + static_cast<int>(std::ceil(longest_px)) + beyond});
  while (grow_to_belt && edge && window_end < limit) {
    const int grown = std::min(limit, window_end + beyond);
    const auto further = edge_before(grown);
    if (!further || *further <= *edge) break;
    edge = further;
    window_end = grown;
  }
  return edge;
}

bool Inspector::wholly_in_view(const Inspection& in, cv::Size image) const {
  if (!in.located) return true;
  // A well matched pose is where the part is; a poor one only within the slack.
  const double slack = in.score >= recipe_.min_score ? 0.0 : kPoorPoseSlackMm * frame_.px_per_mm;
  return outline_in_frame(in.outline_px, image, slack);
}

std::vector<Inspection> Inspector::inspect_all(const cv::Mat& image, int max_parts) {
  vision::SearchParams sp;
  sp.min_score = std::min(recipe_.min_score, 0.3);
  sp.max_matches = std::max(1, max_parts);
  searcher_.find(model_, image, sp, matches_);
  std::vector<Inspection> out;
  for (const vision::Match& m : matches_) out.push_back(judge(image, m));
  return out;
}

Inspection Inspector::judge(const cv::Mat& image, const vision::Match& m) {
  Inspection in;
  in.located = true;
  in.score = m.score;
  in.center_px = part_point(m);
  in.angle_deg = m.angle_deg;
  place_outline(m, in);
  const vision::Verification v = verifier_.verify(image, m);
  const double ppm2 = frame_.px_per_mm * frame_.px_per_mm;
  for (const auto& d : v.defects) in.defects.push_back({d.box_px, d.area_px / ppm2});
  for (const auto& h : v.covered_holes) in.covered_holes_px.push_back(h.box_px);
  in.size_along_mm = v.size_along_px / frame_.px_per_mm;
  in.size_across_mm = v.size_across_px / frame_.px_per_mm;
  in.verdict = decide(in);
  return in;
}

void Inspector::place_outline(const vision::Match& m, Inspection& in) const {
  if (outline_.empty()) return;
  // The match's pose maps template offsets to the image as cv::getRotationMatrix2D does.
  const double a = m.angle_deg * CV_PI / 180.0;
  const double c = std::cos(a) * m.scale, s = std::sin(a) * m.scale;
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (const cv::Point2d& p : outline_) {
    const double x = m.center_px.x + c * p.x + s * p.y;
    const double y = m.center_px.y - s * p.x + c * p.y;
    x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
  }
  // Pixel centres are at integers: the outline's outer pixels cover half a pixel more.
  in.outline_px = cv::Rect2d(x0 - 0.5, y0 - 0.5, x1 - x0 + 1.0, y1 - y0 + 1.0);
  in.lead_x_px = x1;
}

cv::Point2d Inspector::part_point(const vision::Match& m) const {
  const double a = m.angle_deg * CV_PI / 180.0;
  const double c = std::cos(a) * m.scale, s = std::sin(a) * m.scale;
  const double ox = recipe_.origin_x_px, oy = recipe_.origin_y_px;
  return {m.center_px.x + c * ox + s * oy, m.center_px.y - s * ox + c * oy};
}

Verdict Inspector::decide(const Inspection& in) const {
  const auto& on = recipe_.reasons;
  auto reject = [](Reason r) { return Verdict{false, r}; };
  if (!in.located) return on.no_match ? reject(Reason::no_match) : Verdict{true, Reason::none};
  if (on.low_score && in.score < recipe_.min_score) return reject(Reason::low_score);
  if (on.missing_hole && !in.covered_holes_px.empty()) return reject(Reason::missing_hole);
  if (on.defect && !in.defects.empty()) return reject(Reason::defect);
  if (on.size && recipe_.size_x_mm > 0) {
    const bool off = std::abs(in.size_along_mm - recipe_.size_x_mm) > recipe_.size_tolerance_mm ||
                     std::abs(in.size_across_mm - recipe_.size_y_mm) > recipe_.size_tolerance_mm;
    if (off) return reject(Reason::size);
  }
  return {true, Reason::none};
}

}  // namespace cell::line
