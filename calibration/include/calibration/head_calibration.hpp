#pragma once
// The pan/tilt head's geometry (head_geometry.hpp) from views of a chessboard lying flat on the
// belt, taken with the head at several known poses (and, optionally, with the belt moved between
// views so the board rides downstream while the head follows it).
//
// Each view's corners are undistorted with the intrinsics, then one least-squares fit
// (Levenberg-Marquardt on the reprojection error of every corner of every view) finds the head's
// base (pivot and axes) and the camera's mount on it. The start comes from the views themselves:
// a pair that differs only in pan shows the pan axis, a pair that differs only in tilt the tilt
// axis, and the camera centres place the pivot. The board's edges are taken as parallel to the
// belt (as for `cell calibrate scale`); `travel` says which image direction the belt moves towards
// at the inspection pose (0, 0), and the belt frame's origin is where the optical axis meets the
// belt at that pose.
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "calibration/belt_scale.hpp"
#include "calibration/calibration.hpp"
#include "calibration/intrinsics.hpp"

namespace calibration {

struct HeadView {
  std::string name;
  double pan_deg = 0.0;   // the pose the head was at (read back from the head)
  double tilt_deg = 0.0;
  double travel_mm = 0.0;  // belt travel when the view was taken (0: the belt did not move)
  cv::Mat gray;            // as grabbed (CV_8UC1)
};

// The same with the board already found: undistorted corners, in board_points_mm() order.
struct HeadCorners {
  std::string name;
  double pan_deg = 0.0;
  double tilt_deg = 0.0;
  double travel_mm = 0.0;
  std::vector<cv::Point2d> px;
};

struct HeadCalResult {
  HeadGeometry head;  // present = false on failure
  std::vector<ImageResidual> per_view;
  std::vector<std::string> refused_views;  // board not found
  std::string error;
};

inline constexpr int kMinHeadViews = 5;

// `intrinsics` must be present (the pinhole of the fit is theirs).
HeadCalResult calibrate_head(const std::vector<HeadView>& views, const BoardSpec& board,
                             const Intrinsics& intrinsics, Travel travel);

HeadCalResult solve_head(const std::vector<HeadCorners>& views, const BoardSpec& board,
                         const Intrinsics& intrinsics, Travel travel);

}  // namespace calibration
