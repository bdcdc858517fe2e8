#pragma once
// A product recipe, validated: everything the inspection needs for one product.
// Loaded once from recipes/products/NAME/recipe.yaml by the loader; plain data afterwards.
#include <filesystem>
#include <string>

#include <opencv2/core.hpp>

namespace recipes {

enum class MatchMethod { l1, l2, ncc };

struct RejectReasonsEnabled {
  bool no_match = true;
  bool low_score = true;
  bool defect = true;
  bool size = true;
  bool missing_hole = true;
};

// The light a recipe was checked against when taught: every good sample, turned brighter and
// darker by these, still passes.
struct LightRange {
  double gain_min = 0.85;
  double gain_max = 1.15;
  double offset_gray = 8.0;  // + and -
  double vignetting = 0.1;   // 1 - v (r / r_corner)^2 about the frame's centre
};

struct Recipe {
  int schema_version = 1;         // of recipe.yaml; see docs/recipes.md
  std::string name;               // product name, e.g. "gear20" (also the folder's name)
  std::string description;        // free text for the operator
  int number = 0;                 // what the PLC selects (1..65535)
  std::filesystem::path folder;   // where recipe.yaml was read from
  MatchMethod method = MatchMethod::ncc;
  double min_score = 0.7;         // similarity in [0,1] ([-1,1] for NCC) to count as a match
  double angle_min_deg = -180.0;  // rotation search range
  double angle_max_deg = 180.0;
  double scale_min = 1.0;
  double scale_max = 1.0;
  int pyramid_levels = 0;         // 0 = chosen from the template's size and texture
  bool light_normalized = false;  // l1/l2: window gain and offset brought to the template's first
  LightRange light;               // what teach checked the recipe against
  double size_x_mm = 0.0;         // expected part size on the belt (along, across the belt)
  double size_y_mm = 0.0;
  double size_tolerance_mm = 1.0;
  double defect_threshold = 40.0;  // gray-level deviation from the golden template, after gain fit
  double min_defect_area_mm2 = 2.0;
  int max_parts_in_view = 4;
  RejectReasonsEnabled reasons;
  cv::Mat template_image;         // CV_8UC1, the golden part
  cv::Mat template_mask;          // CV_8UC1, 255 = part, 0 = don't care (background); may be empty
  // CV_8UC1, template-sized; may be empty. Where every taught good showed the belt: 255 = a hole
  // through the part (the belt must show there), 128 = belt around the part (what a hole is
  // compared with), 0 = neither.
  cv::Mat template_belt;
  double template_px_per_mm = 3.0;  // scale the template was taught at
  // The part's point from the template's centre (template px, turned with the part): what the
  // cell reports as the part's position (HALCON's model origin, Cognex's fixture point).
  double origin_x_px = 0.0;
  double origin_y_px = 0.0;
  std::filesystem::path template_image_file;  // as resolved inside `folder`
  std::filesystem::path template_mask_file;   // empty when there is no mask
  std::filesystem::path template_belt_file;   // empty when there is no belt mask
};

const char* to_string(MatchMethod m);

}  // namespace recipes
