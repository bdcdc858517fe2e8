#pragma once
// Teaching a recipe from sample images of good (and optionally bad) parts on the belt: find and
// crop the part, build the golden template and its care mask from the aligned good samples, set
// the thresholds from their spread, and check that the recipe judges every sample right with the
// same Inspector the line uses.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "cell/line/verdict.hpp"
#include "recipes/recipe.hpp"

namespace cell::app {

// The line, as the commands and the composition root speak of it.
using namespace cell::line;

struct TeachOptions {
  std::string name;
  int number = 0;
  std::optional<cv::Rect> roi;          // where the part lies in every sample; empty = whole image
  double px_per_mm = 3.0;               // the camera's scale on the belt
  recipes::MatchMethod method = recipes::MatchMethod::ncc;
  double min_defect_area_mm2 = 1.0;
  std::optional<double> angle_range_deg;  // +- this; default: learned from the samples
};

struct TeachSample {
  std::string name;
  cv::Mat gray;  // CV_8UC1, the whole camera image
};

struct SampleReport {
  std::string name;
  bool good = true;
  bool found = false;          // the part was segmented in the image
  double score = 0.0;          // match similarity with the final template
  double defect_mm2 = 0.0;     // largest defect at the final threshold
  double defect_limit_gray = 0.0;  // highest defect threshold at which it still shows a defect
  double size_x_mm = 0.0, size_y_mm = 0.0;
  Verdict verdict;
};

struct TeachResult {
  std::optional<recipes::Recipe> recipe;  // set when the recipe separates the samples
  std::string error;                      // why not
  std::vector<SampleReport> samples;
  double worst_good_score = 0.0;
  std::optional<double> best_bad_score;          // among bad samples not caught by a defect
  double good_clean_from_gray = 0.0;             // largest defect region on a held-out good, mm^2
  std::optional<double> bad_caught_up_to_gray;   // smallest largest-region over the bads, mm^2
  double defect_ratio = 0.0;                     // the latter over the former
  std::optional<double> good_clean_from_t;       // lowest threshold where the goods are clean
  std::optional<double> bad_caught_to_t;         // highest where every bad still shows a defect
  double size_wobble_mm = 0.0;                   // a good's size under half-pixel and noise changes
  std::string summary;                           // human-readable margins and verdicts
};

TeachResult teach_recipe(const std::vector<TeachSample>& good, const std::vector<TeachSample>& bad,
                         const TeachOptions& options);

// The bounding box of the part in an image, as teach segments it (belt model from the border).
std::optional<cv::Rect> find_part_box(const cv::Mat& gray);

// Writes folder/{recipe.yaml, template.png, mask.png, README.md} through a temporary folder and
// loads it back with the recipe loader; "" on success, else why it failed (nothing left behind).
std::string write_recipe_folder(const recipes::Recipe& recipe, const std::filesystem::path& folder,
                                const std::string& readme);

}  // namespace cell::app
