#include "calibration/intrinsics.hpp"

#include <cmath>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace calibration {

bool find_board_corners(const cv::Mat& gray, const BoardSpec& board,
                        std::vector<cv::Point2f>& corners) {
  corners.clear();
  if (gray.empty() || gray.type() != CV_8UC1) return false;
  const cv::Size pattern(board.cols, board.rows);
  const int flags = cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE;
  if (!cv::findChessboardCorners(gray, pattern, corners, flags)) return false;
  // The refinement window must stay inside one square: half the smallest corner spacing.
  double spacing = 1e9;
  for (int r = 0; r < board.rows; ++r)
    for (int c = 0; c + 1 < board.cols; ++c) {
      const auto& a = corners[static_cast<std::size_t>(r * board.cols + c)];
      const auto& b = corners[static_cast<std::size_t>(r * board.cols + c + 1)];
      spacing = std::min(spacing, std::hypot(double{a.x - b.x}, double{a.y - b.y}));
    }
  const int half = std::clamp(static_cast<int>(spacing * 0.4), 2, 11);
  cv::cornerSubPix(gray, corners, cv::Size(half, half), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 100, 1e-4));
  return true;
}

std::vector<cv::Point3f> board_points_mm(const BoardSpec& board) {
  std::vector<cv::Point3f> p;
  for (int r = 0; r < board.rows; ++r)
    for (int c = 0; c < board.cols; ++c)
      p.emplace_back(static_cast<float>(c * board.square_mm), static_cast<float>(r * board.square_mm),
                     0.0f);
  return p;
}

IntrinsicsResult calibrate_intrinsics(const std::vector<NamedImage>& images,
                                      const BoardSpec& board) {
  IntrinsicsResult out;
  Intrinsics& k = out.intrinsics;
  std::vector<std::vector<cv::Point3f>> object;
  std::vector<std::vector<cv::Point2f>> image;
  std::vector<std::string> names;
  cv::Size size;
  for (const NamedImage& img : images) {
    std::vector<cv::Point2f> corners;
    const bool same_size = size.empty() || img.gray.size() == size;
    if (!same_size || !find_board_corners(img.gray, board, corners)) {
      k.refused_images.push_back(img.name + (same_size ? "" : " (other image size)"));
      continue;
    }
    size = img.gray.size();
    object.push_back(board_points_mm(board));
    image.push_back(std::move(corners));
    names.push_back(img.name);
  }
  if (static_cast<int>(image.size()) < kMinCalibrationImages) {
    out.error = "a board found in at least " + std::to_string(kMinCalibrationImages) +
                " images, got " + std::to_string(image.size());
    return out;
  }
  cv::Mat K, D;
  std::vector<cv::Mat> rvecs, tvecs;
  // k3 is fixed at 0: with boards that do not reach the image corners a free k3 fits the
  // corners seen and extrapolates badly beyond them (OpenCV's own advice for non-fisheye lenses).
  k.rms_px = cv::calibrateCamera(object, image, size, K, D, rvecs, tvecs, cv::CALIB_FIX_K3,
                                 cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS,
                                                  100, 1e-12));
  for (std::size_t v = 0; v < image.size(); ++v) {
    std::vector<cv::Point2f> projected;
    cv::projectPoints(object[v], rvecs[v], tvecs[v], K, D, projected);
    double sum = 0.0;
    for (std::size_t p = 0; p < projected.size(); ++p) {
      const cv::Point2f e = projected[p] - image[v][p];
      sum += double{e.x} * e.x + double{e.y} * e.y;
    }
    k.per_image.push_back({names[v], std::sqrt(sum / static_cast<double>(projected.size()))});
  }
  k.present = true;
  k.image_width = size.width;
  k.image_height = size.height;
  k.fx = K.at<double>(0, 0);
  k.fy = K.at<double>(1, 1);
  k.cx = K.at<double>(0, 2);
  k.cy = K.at<double>(1, 2);
  for (int n = 0; n < 5; ++n) k.dist[static_cast<std::size_t>(n)] = D.at<double>(0, n);
  k.board_cols = board.cols;
  k.board_rows = board.rows;
  k.square_mm = board.square_mm;
  return out;
}

cv::Matx33d camera_matrix(const Intrinsics& k) {
  return {k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0};
}

cv::Mat dist_coeffs(const Intrinsics& k) {
  cv::Mat d(1, 5, CV_64F);
  for (int n = 0; n < 5; ++n) d.at<double>(0, n) = k.dist[static_cast<std::size_t>(n)];
  return d;
}

std::vector<cv::Point2d> undistort_points(const Intrinsics& k, const std::vector<cv::Point2d>& px) {
  if (!k.present || px.empty()) return px;
  std::vector<cv::Point2d> out;
  const cv::Matx33d K = camera_matrix(k);
  // Iterate to convergence: the default 5 iterations leave ~0.1 px at the corners of a
  // strongly distorted lens.
  cv::undistortPoints(px, out, K, dist_coeffs(k), cv::noArray(), K,
                      cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-10));
  return out;
}

}  // namespace calibration
