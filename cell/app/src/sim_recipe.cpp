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
  r.template_image = s.gray.clone();
  r.template_mask = s.alpha >= 250;
  r.template_px_per_mm = px_per_mm;
  return r;
}

}  // namespace cell::app
