#include "cell/app/sim_recipe.hpp"

#include <opencv2/imgproc.hpp>

namespace cell::app {

recipes::Recipe minimal_sim_recipe(sim::Product product, double px_per_mm) {
  sim::PartLook look;
  look.product = product;
  const sim::Sprite s = sim::render_part(look, px_per_mm);
  const sim::PartSizeMm size = sim::nominal_size(product);
  recipes::Recipe r;
  r.name = product == sim::Product::gear ? "gear20" : "can330";
  r.number = product == sim::Product::gear ? 2 : 1;
  r.method = recipes::MatchMethod::ncc;
  r.min_score = 0.8;
  if (product == sim::Product::can) {
    r.angle_min_deg = -5;
    r.angle_max_deg = 5;
  }
  r.size_x_mm = size.along_mm;
  r.size_y_mm = size.across_mm;
  r.size_tolerance_mm = 1.5;
  r.defect_threshold = 45;
  r.min_defect_area_mm2 = 1.0;
  // The template keeps a ring of plain belt around the part, and the mask covers the part grown
  // by that ring: the part's outline against the belt is what locates a low-texture part.
  constexpr int kRingPx = 5;
  constexpr double kBeltGray = 45.0;
  cv::Mat gray, alpha;
  s.gray.convertTo(gray, CV_32F);
  s.alpha.convertTo(alpha, CV_32F, 1.0 / 255.0);
  cv::Mat composed = gray.mul(alpha) + (1.0 - alpha) * kBeltGray;
  cv::copyMakeBorder(composed, composed, kRingPx, kRingPx, kRingPx, kRingPx, cv::BORDER_CONSTANT,
                     cv::Scalar(kBeltGray));
  composed.convertTo(r.template_image, CV_8U);
  cv::Mat part = s.alpha > 0;
  cv::copyMakeBorder(part, part, kRingPx, kRingPx, kRingPx, kRingPx, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::dilate(part, r.template_mask,
             cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * kRingPx - 1, 2 * kRingPx - 1)));
  r.template_px_per_mm = px_per_mm;
  return r;
}

}  // namespace cell::app
