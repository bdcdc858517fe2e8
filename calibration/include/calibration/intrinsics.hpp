#pragma once
// Camera intrinsics from chessboard images (OpenCV: findChessboardCorners, cornerSubPix,
// calibrateCamera), with the reprojection error per image and overall.
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "calibration/calibration.hpp"

namespace calibration {

struct BoardSpec {
  int cols = 9;  // inner corners across
  int rows = 6;  // inner corners down
  double square_mm = 10.0;
};

struct NamedImage {
  std::string name;
  cv::Mat gray;  // CV_8UC1
};

// Inner corners in row-major board order, refined to subpixel. False when not found whole.
bool find_board_corners(const cv::Mat& gray, const BoardSpec& board,
                        std::vector<cv::Point2f>& corners);

// The board's corner positions in its own plane (z = 0), millimetres.
std::vector<cv::Point3f> board_points_mm(const BoardSpec& board);

struct IntrinsicsResult {
  Intrinsics intrinsics;  // present = false on failure
  std::string error;      // why it failed ("" when it worked)
};

inline constexpr int kMinCalibrationImages = 5;

// Images where the board is not found are listed in intrinsics.refused_images. Needs at least
// kMinCalibrationImages usable images of one size.
IntrinsicsResult calibrate_intrinsics(const std::vector<NamedImage>& images,
                                      const BoardSpec& board);

cv::Matx33d camera_matrix(const Intrinsics& k);
cv::Mat dist_coeffs(const Intrinsics& k);  // 1x5 CV_64F

// Image points -> where an ideal (distortion-free) camera with the same matrix would see them.
std::vector<cv::Point2d> undistort_points(const Intrinsics& k, const std::vector<cv::Point2d>& px);

}  // namespace calibration
