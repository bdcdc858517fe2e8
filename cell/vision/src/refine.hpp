// Least-squares pose refinement: the last step of a search, after the pose grid's parabola fit.
//
// The grid search places a part to within about a tenth of a pixel and a fifth of a degree: its
// rotated templates are resampled copies and its peak fit is separable in x, y and angle. This
// step instead aligns the full-resolution template itself, continuously, by Gauss-Newton on
//   sum over points p of ( I(W(p)) - a T(p) - b )^2,   W(p) = centre + scale * R(angle) p,
// where a, b (gain and offset) are eliminated in closed form, so what is maximised is the same
// zero-mean correlation the search scores. It is the inverse compositional form ("project out",
// Baker & Matthews): the template's gradients, the Jacobian and the Hessian are computed once when
// the model is trained, and an iteration costs one bilinear sample of the image per point.
//
// The points are the template's care pixels with the strongest gradients (edges and texture carry
// the position; flat pixels only add noise), thinned evenly over the template to a bounded count.
#pragma once
#include <array>
#include <cstddef>
#include <vector>

#include <opencv2/core.hpp>

#include "kernels.hpp"

namespace cell::vision::detail {

struct RefineModel {
  static constexpr int kMaxParams = 4;  // x, y, angle, scale
  int params = 0;                       // 3 (rigid) or 4 (with scale); 0 = nothing to refine with
  std::vector<float> px, py;            // point offsets from the template centre (template px)
  std::vector<float> t;                 // template value at each point, zero mean over the points
  double t_norm2 = 0;                   // sum t^2
  std::array<std::vector<float>, kMaxParams> sd;  // steepest-descent images, projected off {1, t}
  std::array<std::array<double, kMaxParams>, kMaxParams> h_inv{};
  double radius = 0;                    // largest |p|: turns an angle step into pixels
  double x_min = 0, x_max = 0, y_min = 0, y_max = 0;  // the points' bounding box
  bool empty() const { return params == 0; }
  RefinePoints points() const {
    RefinePoints p;
    p.px = px.data(), p.py = py.data(), p.t = t.data();
    for (int k = 0; k < params; ++k) p.sd[k] = sd[static_cast<std::size_t>(k)].data();
    p.n = px.size();
    p.np = params;
    return p;
  }
  std::size_t bytes() const { return (3 + static_cast<std::size_t>(params)) * px.size() * sizeof(float); }
};

// Builds the refinement points of a template (CV_8UC1) and its binary care mask (0/255).
// `with_scale` adds scale as a fourth parameter. Leaves params = 0 for a template too flat to
// refine on.
RefineModel make_refine_model(const cv::Mat& templ8u, const cv::Mat& mask, bool with_scale);

struct RefinePose {
  double x = 0, y = 0;   // template centre in the image
  double angle_deg = 0;  // as Match::angle_deg
  double scale = 1;
};

// Refines `pose` in `image8u` by at most `max_iterations` Gauss-Newton steps. Returns false and
// leaves the pose as it was when a point leaves the image, the part's contrast vanishes, the
// steps do not settle, or the result wanders further than the grid could have been off (more
// than `max_shift_px` or `max_turn_deg`) or correlates worse than the start.
bool refine_pose(const RefineModel& rm, const cv::Mat& image8u, RefinePose& pose, double max_shift_px,
                 double max_turn_deg, const Kernels& kernels, int max_iterations = 10);

}  // namespace cell::vision::detail
