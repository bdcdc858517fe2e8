#pragma once
// An edge caliper along the belt's travel (image x), in the spirit of HALCON's measure_pos or a
// Cognex Caliper: where does a part end? It reads the image itself, so it holds where a template
// pose cannot be trusted (a part whose print is missing or wrong matches at a wrong angle).
#include <optional>

#include <opencv2/core.hpp>

namespace cell::vision {

struct CaliperParams {
  int belt_columns = 4;    // the window's last columns are belt: its level and spread come from them
  double min_step = 3.0;   // gray levels (3-row mean) a part pixel differs from the belt, at least
  double noise_factor = 4.0;  // ... and at least this many of the belt's robust sigmas
  int min_rows = 5;        // a column is part when this many of its rows stand out (not one speck)
  int min_columns = 2;     // ... and the part's end is followed by this many part columns
};

// The centre x (image px) of the last column of `window` that belongs to a part, searching from
// the window's right (downstream) end. The window must end on belt beyond the part. Nothing when
// the window is too small or holds no part.
std::optional<double> last_part_column(const cv::Mat& gray8, const cv::Rect& window, const CaliperParams& p = {});

}  // namespace cell::vision
