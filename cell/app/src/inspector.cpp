#include "cell/app/inspector.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace cell::app {
namespace {

vision::MatchModel train(const recipes::Recipe& r) {
  vision::ModelParams p;
  p.method = to_score_method(r.method);
  p.angle_min_deg = r.angle_min_deg;
  p.angle_max_deg = r.angle_max_deg;
  p.scale_min = r.scale_min;
  p.scale_max = r.scale_max;
  p.pyramid_levels = r.pyramid_levels;
  return vision::MatchModel::train(r.template_image, r.template_mask, p);
}

// The part's convex outline in the template, relative to the template centre. Where the part ends
// is read from the template image itself (the level of its border, which is belt, against the
// level inside), so the reject arm aims at the part's real edge whatever point of the part the
// template happens to be centred on.
std::vector<cv::Point2d> part_outline(const cv::Mat& templ) {
  std::vector<std::uint8_t> border, all;
  for (int y = 0; y < templ.rows; ++y) {
    for (int x = 0; x < templ.cols; ++x) {
      const bool edge = x < 2 || y < 2 || x >= templ.cols - 2 || y >= templ.rows - 2;
      (edge ? border : all).push_back(templ.at<std::uint8_t>(y, x));
    }
  }
  std::vector<cv::Point2d> out;
  if (border.empty() || all.empty()) return out;
  auto median = [](std::vector<std::uint8_t>& v) {
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
    return static_cast<double>(v[v.size() / 2]);
  };
  const double belt = median(border);
  const double inside = median(all);
  // A low step, so a part's shaded (dark) side still counts as part.
  const double step = std::max(6.0, 0.06 * std::abs(inside - belt));
  cv::Mat diff;
  cv::absdiff(templ, cv::Scalar(belt), diff);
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

}  // namespace

vision::ScoreMethod to_score_method(recipes::MatchMethod m) {
  switch (m) {
    case recipes::MatchMethod::l1: return vision::ScoreMethod::l1;
    case recipes::MatchMethod::l2: return vision::ScoreMethod::l2;
    case recipes::MatchMethod::ncc: return vision::ScoreMethod::ncc;
  }
  return vision::ScoreMethod::ncc;
}

const char* to_string(Reason r) {
  switch (r) {
    case Reason::none: return "none";
    case Reason::no_match: return "no_match";
    case Reason::low_score: return "low_score";
    case Reason::defect: return "defect";
    case Reason::size: return "size";
    case Reason::not_inspected: return "not_inspected";
  }
  return "unknown";
}

Inspector::Inspector(const recipes::Recipe& recipe, calibration::BeltFrame frame)
    : recipe_(recipe), frame_(frame), model_(train(recipe)), outline_(part_outline(recipe.template_image)) {
  verify_params_.defect_threshold = recipe.defect_threshold;
  verify_params_.min_defect_area_px = recipe.min_defect_area_mm2 * frame.px_per_mm * frame.px_per_mm;
}

Inspection Inspector::inspect(const cv::Mat& image, const cv::Rect& blob_px) {
  Inspection in;
  vision::SearchParams sp;
  // The part's centre lies inside its blob; search a little wider for a cut-short blob.
  sp.roi = vision::search_window(blob_px, model_, image.size());
  // Candidates well below the recipe's score are still located, so a damaged part is reported
  // as low_score (with its position) rather than no_match.
  sp.min_score = std::min(recipe_.min_score, 0.3);
  sp.max_matches = 1;
  searcher_.find(model_, image, sp, matches_);
  if (matches_.empty()) {
    in.verdict = decide(in);
    return in;
  }
  return judge(image, matches_.front());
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
  in.center_px = m.center_px;
  in.angle_deg = m.angle_deg;
  place_outline(m, in);
  const vision::Verification v = vision::verify(model_, image, m, verify_params_);
  const double ppm2 = frame_.px_per_mm * frame_.px_per_mm;
  for (const auto& d : v.defects) in.defects.push_back({d.box_px, d.area_px / ppm2});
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
  in.center_px = {(x0 + x1) / 2.0, (y0 + y1) / 2.0};
}

Verdict Inspector::decide(const Inspection& in) const {
  const auto& on = recipe_.reasons;
  auto reject = [](Reason r) { return Verdict{false, r}; };
  if (!in.located) return on.no_match ? reject(Reason::no_match) : Verdict{true, Reason::none};
  if (on.low_score && in.score < recipe_.min_score) return reject(Reason::low_score);
  if (on.defect && !in.defects.empty()) return reject(Reason::defect);
  if (on.size && recipe_.size_x_mm > 0) {
    const bool off = std::abs(in.size_along_mm - recipe_.size_x_mm) > recipe_.size_tolerance_mm ||
                     std::abs(in.size_across_mm - recipe_.size_y_mm) > recipe_.size_tolerance_mm;
    if (off) return reject(Reason::size);
  }
  return {true, Reason::none};
}

}  // namespace cell::app
