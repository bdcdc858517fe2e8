#include "calibration/belt_scale.hpp"

#include <cmath>
#include <complex>
#include <numbers>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace calibration {
namespace {

using Complex = std::complex<double>;

struct Similarity {
  double scale = 0.0;      // px per mm
  double angle_deg = 0.0;  // of the board's x axis in the image
  double rms_px = 0.0;
};

// Least squares p = a * b + t over complex numbers (a = scale * e^(i angle)): closed form.
Similarity fit_similarity(const std::vector<cv::Point2d>& board_mm,
                          const std::vector<cv::Point2d>& image_px) {
  const std::size_t n = board_mm.size();
  Complex mb, mp;
  for (std::size_t i = 0; i < n; ++i) {
    mb += Complex(board_mm[i].x, board_mm[i].y);
    mp += Complex(image_px[i].x, image_px[i].y);
  }
  mb /= static_cast<double>(n);
  mp /= static_cast<double>(n);
  Complex num;
  double den = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const Complex b = Complex(board_mm[i].x, board_mm[i].y) - mb;
    const Complex p = Complex(image_px[i].x, image_px[i].y) - mp;
    num += std::conj(b) * p;
    den += std::norm(b);
  }
  const Complex a = num / den;
  double sq = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const Complex b = Complex(board_mm[i].x, board_mm[i].y) - mb;
    const Complex p = Complex(image_px[i].x, image_px[i].y) - mp;
    sq += std::norm(a * b - p);
  }
  return {std::abs(a), std::arg(a) * 180.0 / std::numbers::pi, std::sqrt(sq / static_cast<double>(n))};
}

// The board (or part) edges are taken as parallel to the belt: reduce its angle to the small
// mounting rotation, then place the belt's x where the operator said the belt goes.
void set_axes(BeltFrame& f, double object_angle_deg, Travel travel) {
  double delta = std::fmod(object_angle_deg, 90.0);
  if (delta > 45.0) delta -= 90.0;
  if (delta <= -45.0) delta += 90.0;
  const bool along_y = travel == Travel::plus_y || travel == Travel::minus_y;
  f.travel_angle_deg = delta + (along_y ? 90.0 : 0.0);
  f.travel_sign_x = (travel == Travel::minus_x || travel == Travel::minus_y) ? -1 : +1;
}

void set_axis_point(BeltFrame& f, const Intrinsics& k, cv::Size size) {
  f.axis_x_px = k.present ? k.cx : (size.width - 1) / 2.0;
  f.axis_y_px = k.present ? k.cy : (size.height - 1) / 2.0;
}

}  // namespace

ScaleResult scale_from_chessboard(const cv::Mat& gray, const BoardSpec& board,
                                  const Intrinsics& intrinsics, Travel travel) {
  ScaleResult out;
  std::vector<cv::Point2f> corners;
  if (!find_board_corners(gray, board, corners)) {
    out.error = "a chessboard of " + std::to_string(board.cols) + "x" + std::to_string(board.rows) +
                " inner corners in the image, found none";
    return out;
  }
  std::vector<cv::Point2d> px(corners.begin(), corners.end());
  px = undistort_points(intrinsics, px);
  std::vector<cv::Point2d> mm;
  for (const auto& p : board_points_mm(board)) mm.emplace_back(p.x, p.y);
  const Similarity s = fit_similarity(mm, px);
  BeltFrameCal& cal = out.cal;
  cal.present = true;
  cal.method = "chessboard";
  cal.frame.px_per_mm = s.scale;
  cal.residual_px = s.rms_px;
  set_axes(cal.frame, s.angle_deg, travel);
  set_axis_point(cal.frame, intrinsics, gray.size());
  out.residual_mm = s.rms_px / s.scale;
  return out;
}

ScaleResult scale_from_reference_part(const cv::Mat& gray, double size_x_mm, double size_y_mm,
                                      PartShape shape, const Intrinsics& intrinsics,
                                      Travel travel) {
  ScaleResult out;
  cv::Mat img = gray;
  if (intrinsics.present) {
    const cv::Matx33d K = camera_matrix(intrinsics);
    cv::undistort(gray, img, K, dist_coeffs(intrinsics), K);
  }
  cv::Mat bin;
  cv::threshold(img, bin, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
  if (cv::countNonZero(bin) * 2 > bin.rows * bin.cols) cv::bitwise_not(bin, bin);  // part = minority
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(bin, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  const std::vector<cv::Point>* best = nullptr;
  double best_area = 0.0;
  for (const auto& c : contours) {
    const cv::Rect r = cv::boundingRect(c);
    const bool inside = r.x > 2 && r.y > 2 && r.br().x < img.cols - 2 && r.br().y < img.rows - 2;
    const double a = cv::contourArea(c);
    if (inside && a > best_area) best_area = a, best = &c;
  }
  if (best == nullptr || best_area < 100.0) {
    out.error = "one reference part inside the image, contrasting with the belt, found none";
    return out;
  }
  // Partial-pixel area: each pixel near the edge counts by where its gray lies between the
  // belt's and the part's mean levels; this is far finer than counting thresholded pixels.
  cv::Mat part(img.size(), CV_8UC1, cv::Scalar(0));
  cv::drawContours(part, std::vector<std::vector<cv::Point>>{*best}, 0, cv::Scalar(255), cv::FILLED);
  cv::Mat inner, outer;
  const cv::Mat k = cv::getStructuringElement(cv::MORPH_ELLIPSE, {7, 7});
  cv::erode(part, inner, k);
  cv::dilate(part, outer, k);
  cv::Mat ring_out;
  cv::dilate(outer, ring_out, k);
  ring_out -= outer;
  const double fg = cv::mean(img, inner)[0];
  const double bg = cv::mean(img, ring_out)[0];
  if (std::abs(fg - bg) < 10.0) {
    out.error = "a part contrasting with the belt by at least 10 gray levels, got " +
                std::to_string(std::abs(fg - bg));
    return out;
  }
  cv::Mat f;
  img.convertTo(f, CV_64F);
  f = (f - bg) / (fg - bg);
  cv::threshold(f, f, 1.0, 1.0, cv::THRESH_TRUNC);
  cv::threshold(f, f, 0.0, 0.0, cv::THRESH_TOZERO);
  f.setTo(0.0, outer == 0);
  // Area and second moments of the coverage: subpixel size and orientation of the part.
  const cv::Moments m = cv::moments(f, false);
  const double area_px = m.m00;
  const double a = m.mu20 / m.m00, b = m.mu02 / m.m00, c = m.mu11 / m.m00;
  const double root = std::sqrt(0.25 * (a - b) * (a - b) + c * c);
  const double var_long = 0.5 * (a + b) + root, var_short = 0.5 * (a + b) - root;
  const bool rect = shape == PartShape::rectangle;
  // Uniform rectangle of side L: variance L^2/12; uniform ellipse of axis L: L^2/16.
  const double long_px = rect ? std::sqrt(12.0 * var_long) : 4.0 * std::sqrt(var_long);
  const double short_px = rect ? std::sqrt(12.0 * std::max(var_short, 0.0))
                               : 4.0 * std::sqrt(std::max(var_short, 0.0));
  const double area_mm2 = rect ? size_x_mm * size_y_mm : std::numbers::pi / 4.0 * size_x_mm * size_y_mm;
  const double scale = std::sqrt(area_px / area_mm2);
  const double angle = 0.5 * std::atan2(2.0 * c, a - b) * 180.0 / std::numbers::pi;
  BeltFrameCal& cal = out.cal;
  cal.present = true;
  cal.method = "reference_part";
  cal.frame.px_per_mm = scale;
  set_axes(cal.frame, angle, travel);
  set_axis_point(cal.frame, intrinsics, img.size());
  // Residual: how far the part's two measured sides disagree with the single scale.
  const double lx = std::max(size_x_mm, size_y_mm), sy = std::min(size_x_mm, size_y_mm);
  cal.residual_px = std::sqrt(0.5 * (std::pow(long_px - lx * scale, 2) + std::pow(short_px - sy * scale, 2)));
  out.residual_mm = cal.residual_px / scale;
  return out;
}

}  // namespace calibration
