#pragma once
// Renders what a camera with known intrinsics and lens distortion sees of a chessboard (or of a
// flat part) at a known pose: every subsample's ray is undistorted exactly and intersected with
// the board plane, and the subsamples are averaged (anti-aliasing). The ground truth for the
// calibration tests.
#include <array>
#include <cstdint>

#include <opencv2/core.hpp>

#include "calibration/intrinsics.hpp"

namespace calib_test {

struct TrueCamera {
  cv::Size size{640, 480};
  double fx = 800.0, fy = 800.0, cx = 323.5, cy = 236.0;
  std::array<double, 5> dist{-0.22, 0.09, 0.0008, -0.0005, 0.0};
  cv::Matx33d K() const { return {fx, 0, cx, 0, fy, cy, 0, 0, 1}; }
  cv::Mat D() const { return cv::Mat(1, 5, CV_64F, const_cast<double*>(dist.data())).clone(); }
};

// Undistorted normalised ray (x, y) of every subsample of the image, computed once per camera.
class RayMap {
 public:
  RayMap(const TrueCamera& cam, int supersample);
  int supersample() const { return ss_; }
  const TrueCamera& camera() const { return cam_; }
  const cv::Mat& rays() const { return rays_; }  // CV_64FC2, (ss*H) x (ss*W)

 private:
  TrueCamera cam_;
  int ss_;
  cv::Mat rays_;
};

// The gray level of the scene plane at (u, v) mm.
using PlaneTexture = double (*)(double u_mm, double v_mm, const void* ctx);

// Board at pose (rvec, tvec): plane point (u, v, 0) mm -> camera frame R*(u,v,0)+t.
cv::Mat render_plane(const RayMap& rays, const cv::Vec3d& rvec, const cv::Vec3d& tvec,
                     PlaneTexture texture, const void* ctx, double noise_sigma, std::uint64_t seed);

cv::Mat render_board(const RayMap& rays, const calibration::BoardSpec& board, const cv::Vec3d& rvec,
                     const cv::Vec3d& tvec, double noise_sigma, std::uint64_t seed);

// A pose that puts the board's centre at (ox, oy) mm off the optical axis, distance z_mm,
// tilted by (rx, ry, rz) degrees.
void board_pose(const calibration::BoardSpec& board, double rx_deg, double ry_deg, double rz_deg,
                double ox_mm, double oy_mm, double z_mm, cv::Vec3d& rvec, cv::Vec3d& tvec);

}  // namespace calib_test
