#include "calibration/head_calibration.hpp"

#include <cmath>
#include <numbers>

#include <opencv2/calib3d.hpp>

namespace calibration {
namespace {

constexpr double kRad = std::numbers::pi / 180.0;
constexpr int kParams = 12;  // base rvec (rad), pivot (mm), mount rvec (rad), mount t (mm)

cv::Matx33d rodrigues(const double* r) {
  cv::Matx33d R;
  cv::Rodrigues(cv::Vec3d(r[0], r[1], r[2]), R);
  return R;
}

cv::Vec3d rvec_of(const cv::Matx33d& R) {
  cv::Vec3d r;
  cv::Rodrigues(R, r);
  return r;
}

cv::Matx33d link_rotation(const cv::Matx33d& B, double pan_deg, double tilt_deg) {
  const double cp = std::cos(pan_deg * kRad), sp = std::sin(pan_deg * kRad);
  const double ct = std::cos(tilt_deg * kRad), st = std::sin(tilt_deg * kRad);
  return B * cv::Matx33d(cp, -sp, 0, sp, cp, 0, 0, 0, 1) * cv::Matx33d(1, 0, 0, 0, ct, -st, 0, st, ct);
}

// One view in the frame of the board at zero travel: its pose, its corners, and where the board
// had ridden to (travel along the belt's direction on the board).
struct Fit {
  const std::vector<HeadCorners>& views;
  std::vector<cv::Point3d> board;  // corners in the board's own frame
  cv::Vec3d along;                 // the belt's travel direction, in board coordinates
  double fx, fy, cx, cy;

  // Residuals (px) of every corner of every view for parameters p.
  void residuals(const double* p, std::vector<double>& out) const {
    out.clear();
    const cv::Matx33d B = rodrigues(p), M = rodrigues(p + 6);
    const cv::Vec3d pivot(p[3], p[4], p[5]), m(p[9], p[10], p[11]);
    for (const HeadCorners& v : views) {
      const cv::Matx33d L = link_rotation(B, v.pan_deg, v.tilt_deg);
      const cv::Matx33d Rt = (L * M).t();
      const cv::Vec3d C = pivot + L * m;
      for (std::size_t k = 0; k < board.size(); ++k) {
        const cv::Vec3d q = Rt * (cv::Vec3d(board[k]) + along * v.travel_mm - C);
        const double z = q[2] > 1e-6 ? q[2] : 1e-6;
        out.push_back(cx + fx * q[0] / z - v.px[k].x);
        out.push_back(cy + fy * q[1] / z - v.px[k].y);
      }
    }
  }
};

double sum_sq(const std::vector<double>& r) {
  double s = 0;
  for (double x : r) s += x * x;
  return s;
}

// Levenberg-Marquardt with a forward-difference Jacobian: 12 parameters, a few thousand residuals.
void refine(const Fit& fit, double* p) {
  std::vector<double> r, r2;
  fit.residuals(p, r);
  double cost = sum_sq(r), lambda = 1e-3;
  const int n = static_cast<int>(r.size());
  cv::Mat J(n, kParams, CV_64F);
  for (int iter = 0; iter < 200; ++iter) {
    for (int j = 0; j < kParams; ++j) {
      const double h = (j % 6) < 3 ? 1e-7 : 1e-5;  // rotations in rad, translations in mm
      double q[kParams];
      std::copy(p, p + kParams, q);
      q[j] += h;
      fit.residuals(q, r2);
      for (int i = 0; i < n; ++i) J.at<double>(i, j) = (r2[static_cast<std::size_t>(i)] - r[static_cast<std::size_t>(i)]) / h;
    }
    const cv::Mat JtJ = J.t() * J;
    const cv::Mat Jtr = J.t() * cv::Mat(r, false);
    bool improved = false;
    while (lambda < 1e12) {
      cv::Mat A = JtJ.clone();
      for (int j = 0; j < kParams; ++j) A.at<double>(j, j) *= 1.0 + lambda;
      cv::Mat delta;
      cv::solve(A, -Jtr, delta, cv::DECOMP_CHOLESKY);
      double q[kParams];
      for (int j = 0; j < kParams; ++j) q[j] = p[j] + delta.at<double>(j);
      fit.residuals(q, r2);
      const double c2 = sum_sq(r2);
      if (c2 < cost) {
        const double gain = cost - c2;
        std::copy(q, q + kParams, p);
        r.swap(r2);
        cost = c2;
        lambda = std::max(lambda / 3.0, 1e-9);
        improved = gain > 1e-12 * cost;
        break;
      }
      lambda *= 4.0;
    }
    if (!improved) return;
  }
}

// Averages rotation-vector / angle over pairs that differ in one axis only: the axis direction.
// `in_world` chooses R_i R_j^T (an axis fixed in the board frame) or R_j^T R_i (fixed in the camera).
std::optional<cv::Vec3d> axis_from_pairs(const std::vector<HeadCorners>& v,
                                         const std::vector<cv::Matx33d>& R, bool pan_axis) {
  cv::Vec3d sum(0, 0, 0);
  int pairs = 0;
  for (std::size_t i = 0; i < v.size(); ++i)
    for (std::size_t j = 0; j < v.size(); ++j) {
      const double dp = v[i].pan_deg - v[j].pan_deg, dt = v[i].tilt_deg - v[j].tilt_deg;
      const bool pan_only = std::abs(dt) < 1e-6 && dp > 1.0;
      const bool tilt_only = std::abs(dp) < 1e-6 && dt > 1.0;
      if (pan_axis ? !pan_only : !tilt_only) continue;
      const cv::Matx33d rel = pan_axis ? R[i] * R[j].t() : R[j].t() * R[i];
      sum += rvec_of(rel) * (1.0 / ((pan_axis ? dp : dt) * kRad));
      ++pairs;
    }
  if (pairs == 0 || cv::norm(sum) < 1e-9) return std::nullopt;
  return sum * (1.0 / cv::norm(sum));
}

// Where the ray through pixel (u, v) of a camera (R cam->board, C) meets the board plane.
cv::Vec3d on_board(const Fit& f, const cv::Matx33d& R, const cv::Vec3d& C, double u, double v) {
  const cv::Vec3d ray = R * cv::Vec3d((u - f.cx) / f.fx, (v - f.cy) / f.fy, 1.0);
  return C + ray * (-C[2] / ray[2]);
}

cv::Vec3d snap_to_board_axis(const cv::Vec3d& d) {
  if (std::abs(d[0]) >= std::abs(d[1])) return {d[0] > 0 ? 1.0 : -1.0, 0, 0};
  return {0, d[1] > 0 ? 1.0 : -1.0, 0};
}

cv::Point2d travel_direction_px(Travel t) {
  switch (t) {
    case Travel::plus_x: return {1, 0};
    case Travel::minus_x: return {-1, 0};
    case Travel::plus_y: return {0, 1};
    case Travel::minus_y: return {0, -1};
  }
  return {1, 0};
}

// The start: per-view board poses (PnP), the axes from pairs, the pivot by linear least squares.
std::string initial_guess(Fit& fit, Travel travel, double* p) {
  const auto& v = fit.views;
  const cv::Matx33d K(fit.fx, 0, fit.cx, 0, fit.fy, fit.cy, 0, 0, 1);
  std::vector<cv::Point3f> obj;
  for (const auto& b : fit.board) obj.emplace_back(cv::Point3f(b));
  std::vector<cv::Matx33d> R(v.size());
  std::vector<cv::Vec3d> C(v.size());
  std::size_t ref = 0;
  for (std::size_t i = 0; i < v.size(); ++i) {
    cv::Vec3d rvec, tvec;
    if (!cv::solvePnP(obj, v[i].px, K, cv::noArray(), rvec, tvec))
      return "view " + v[i].name + ": the board's pose could not be found";
    cv::Rodrigues(rvec, R[i]);
    R[i] = R[i].t();
    C[i] = -(R[i] * tvec);
    if (std::abs(v[i].pan_deg) + std::abs(v[i].tilt_deg) <
        std::abs(v[ref].pan_deg) + std::abs(v[ref].tilt_deg))
      ref = i;
  }
  const cv::Point2d d = travel_direction_px(travel);
  fit.along = snap_to_board_axis(on_board(fit, R[ref], C[ref], fit.cx + 20 * d.x, fit.cy + 20 * d.y) -
                                 on_board(fit, R[ref], C[ref], fit.cx, fit.cy));
  for (std::size_t i = 0; i < v.size(); ++i) C[i] += fit.along * v[i].travel_mm;
  const auto pan_axis = axis_from_pairs(v, R, true);
  const auto tilt_axis = axis_from_pairs(v, R, false);
  if (!pan_axis || !tilt_axis)
    return "the views need two that differ only in pan and two that differ only in tilt";
  cv::Vec3d x = R[ref] * *tilt_axis;
  const cv::Vec3d z = *pan_axis;
  x -= z * x.dot(z);
  x *= 1.0 / cv::norm(x);
  const cv::Vec3d y = z.cross(x);
  const cv::Matx33d B_at_ref(x[0], y[0], z[0], x[1], y[1], z[1], x[2], y[2], z[2]);
  const cv::Matx33d B = B_at_ref * link_rotation(cv::Matx33d::eye(), -v[ref].pan_deg, 0);
  const cv::Matx33d M = link_rotation(B, v[ref].pan_deg, v[ref].tilt_deg).t() * R[ref];
  // C_i = pivot + L_i * m, for pivot and m.
  cv::Mat A(static_cast<int>(3 * v.size()), 6, CV_64F, cv::Scalar(0)), b(A.rows, 1, CV_64F);
  for (std::size_t i = 0; i < v.size(); ++i) {
    const cv::Matx33d L = link_rotation(B, v[i].pan_deg, v[i].tilt_deg);
    for (int r = 0; r < 3; ++r) {
      const int row = static_cast<int>(3 * i) + r;
      A.at<double>(row, r) = 1.0;
      for (int c = 0; c < 3; ++c) A.at<double>(row, 3 + c) = L(r, c);
      b.at<double>(row) = C[i][r];
    }
  }
  cv::Mat sol;
  cv::solve(A, b, sol, cv::DECOMP_SVD);
  const cv::Vec3d rb = rvec_of(B), rm = rvec_of(M);
  for (int k = 0; k < 3; ++k) {
    p[k] = rb[k];
    p[3 + k] = sol.at<double>(k);
    p[6 + k] = rm[k];
    p[9 + k] = sol.at<double>(3 + k);
  }
  return "";
}

// From the board's frame to the belt frame: x along the travel, z into the belt, origin where the
// optical axis meets the belt at pose (0, 0).
void to_belt_frame(const Fit& fit, const double* p, HeadGeometry& g) {
  const cv::Matx33d B = rodrigues(p), M = rodrigues(p + 6);
  const cv::Vec3d pivot(p[3], p[4], p[5]), m(p[9], p[10], p[11]);
  const cv::Matx33d L0 = link_rotation(B, 0, 0);
  const cv::Matx33d R0 = L0 * M;
  const cv::Vec3d C0 = pivot + L0 * m;
  const cv::Vec3d axis = R0 * cv::Vec3d(0, 0, 1);
  const cv::Vec3d origin = C0 + axis * (-C0[2] / axis[2]);
  const cv::Vec3d zb(0, 0, C0[2] < 0 ? 1.0 : -1.0);  // away from the camera
  const cv::Vec3d xb = fit.along, yb = zb.cross(xb);
  const cv::Matx33d W(xb[0], xb[1], xb[2], yb[0], yb[1], yb[2], zb[0], zb[1], zb[2]);  // board -> belt
  g.base.rotation_deg = deg_from_rotation(W * B);
  g.base.t_mm = W * (pivot - origin);
  g.mount.rotation_deg = rvec_of(M) * (1.0 / kRad);
  g.mount.t_mm = m;
}

}  // namespace

HeadCalResult solve_head(const std::vector<HeadCorners>& views, const BoardSpec& board,
                         const Intrinsics& intrinsics, Travel travel) {
  HeadCalResult out;
  if (!intrinsics.present) {
    out.error = "the head's calibration needs the camera's intrinsics (cell calibrate intrinsics)";
    return out;
  }
  if (static_cast<int>(views.size()) < kMinHeadViews) {
    out.error = "needs at least " + std::to_string(kMinHeadViews) + " views with the board found, got " +
                std::to_string(views.size());
    return out;
  }
  Fit fit{views, {}, {1, 0, 0}, intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy};
  for (const auto& q : board_points_mm(board)) fit.board.emplace_back(q.x, q.y, q.z);
  for (const auto& v : views)
    if (v.px.size() != fit.board.size()) {
      out.error = "view " + v.name + ": " + std::to_string(v.px.size()) + " corners, the board has " +
                  std::to_string(fit.board.size());
      return out;
    }
  double p[kParams];
  if (std::string why = initial_guess(fit, travel, p); !why.empty()) {
    out.error = why;
    return out;
  }
  refine(fit, p);
  std::vector<double> r;
  fit.residuals(p, r);
  const std::size_t per = 2 * fit.board.size();
  for (std::size_t i = 0; i < views.size(); ++i) {
    double s = 0;
    for (std::size_t k = i * per; k < (i + 1) * per; ++k) s += r[k] * r[k];
    out.per_view.push_back({views[i].name, std::sqrt(s / static_cast<double>(fit.board.size()))});
  }
  HeadGeometry& g = out.head;
  g.fx_px = intrinsics.fx;
  g.fy_px = intrinsics.fy;
  g.cx_px = intrinsics.cx;
  g.cy_px = intrinsics.cy;
  g.method = "board_views";
  g.views = static_cast<int>(views.size());
  g.residual_px = std::sqrt(sum_sq(r) / static_cast<double>(r.size() / 2));
  to_belt_frame(fit, p, g);
  g.present = true;
  return out;
}

HeadCalResult calibrate_head(const std::vector<HeadView>& views, const BoardSpec& board,
                             const Intrinsics& intrinsics, Travel travel) {
  std::vector<HeadCorners> found;
  std::vector<std::string> refused;
  for (const HeadView& v : views) {
    std::vector<cv::Point2f> corners;
    if (!find_board_corners(v.gray, board, corners)) {
      refused.push_back(v.name);
      continue;
    }
    std::vector<cv::Point2d> px(corners.begin(), corners.end());
    found.push_back({v.name, v.pan_deg, v.tilt_deg, v.travel_mm,
                     intrinsics.present ? undistort_points(intrinsics, px) : px});
  }
  HeadCalResult out = solve_head(found, board, intrinsics, travel);
  out.refused_views = std::move(refused);
  return out;
}

}  // namespace calibration
