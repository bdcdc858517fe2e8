#include "board_renderer.hpp"

#include <cmath>
#include <cstring>
#include <numbers>
#include <random>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace calib_test {

RayMap::RayMap(const TrueCamera& cam, int supersample) : cam_(cam), ss_(supersample) {
  const int w = cam.size.width * ss_, h = cam.size.height * ss_;
  std::vector<cv::Point2d> px;
  px.reserve(static_cast<std::size_t>(w) * static_cast<std::size_t>(h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      px.emplace_back((x + 0.5) / ss_ - 0.5, (y + 0.5) / ss_ - 0.5);  // subsample centres
  std::vector<cv::Point2d> rays;
  cv::undistortPoints(px, rays, cam.K(), cam.D(), cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 20, 1e-12));
  rays_ = cv::Mat(h, w, CV_64FC2);
  std::memcpy(rays_.data, rays.data(), rays.size() * sizeof(cv::Point2d));
}

cv::Mat render_plane(const RayMap& map, const cv::Vec3d& rvec, const cv::Vec3d& tvec,
                     PlaneTexture texture, const void* ctx, double noise_sigma, std::uint64_t seed) {
  cv::Matx33d R;
  cv::Rodrigues(rvec, R);
  // Plane (u, v, 1) -> camera ray (x, y, 1) up to scale: H = [r1 r2 t]; invert it.
  const cv::Matx33d H(R(0, 0), R(0, 1), tvec[0], R(1, 0), R(1, 1), tvec[1], R(2, 0), R(2, 1), tvec[2]);
  const cv::Matx33d Hi = H.inv();
  const int ss = map.supersample();
  const cv::Size size = map.camera().size;
  cv::Mat out(size, CV_64F, cv::Scalar(0));
  for (int y = 0; y < map.rays().rows; ++y) {
    const auto* row = map.rays().ptr<cv::Vec2d>(y);
    auto* o = out.ptr<double>(y / ss);
    for (int x = 0; x < map.rays().cols; ++x) {
      const cv::Vec3d p = Hi * cv::Vec3d(row[x][0], row[x][1], 1.0);
      o[x / ss] += texture(p[0] / p[2], p[1] / p[2], ctx);
    }
  }
  out /= static_cast<double>(ss * ss);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, noise_sigma);
  cv::Mat gray(size, CV_8UC1);
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x)
      gray.at<unsigned char>(y, x) =
          cv::saturate_cast<unsigned char>(out.at<double>(y, x) + (noise_sigma > 0 ? noise(rng) : 0.0));
  return gray;
}

namespace {
double board_texture(double u, double v, const void* ctx) {
  const auto& b = *static_cast<const calibration::BoardSpec*>(ctx);
  const double s = b.square_mm;
  const bool in_board = u >= -s && u < b.cols * s && v >= -s && v < b.rows * s;
  if (in_board) {
    const long a = static_cast<long>(std::floor(u / s)) + static_cast<long>(std::floor(v / s));
    return (a % 2 == 0) ? 30.0 : 220.0;
  }
  const bool in_margin = u >= -2 * s && u < (b.cols + 1) * s && v >= -2 * s && v < (b.rows + 1) * s;
  return in_margin ? 220.0 : 90.0;
}
}  // namespace

cv::Mat render_board(const RayMap& rays, const calibration::BoardSpec& board, const cv::Vec3d& rvec,
                     const cv::Vec3d& tvec, double noise_sigma, std::uint64_t seed) {
  return render_plane(rays, rvec, tvec, board_texture, &board, noise_sigma, seed);
}

void board_pose(const calibration::BoardSpec& board, double rx_deg, double ry_deg, double rz_deg,
                double ox_mm, double oy_mm, double z_mm, cv::Vec3d& rvec, cv::Vec3d& tvec) {
  const double k = std::numbers::pi / 180.0;
  cv::Matx33d Rx, Ry, Rz;
  cv::Rodrigues(cv::Vec3d(rx_deg * k, 0, 0), Rx);
  cv::Rodrigues(cv::Vec3d(0, ry_deg * k, 0), Ry);
  cv::Rodrigues(cv::Vec3d(0, 0, rz_deg * k), Rz);
  const cv::Matx33d R = Rx * Ry * Rz;
  cv::Rodrigues(R, rvec);
  const cv::Vec3d centre((board.cols - 1) * board.square_mm / 2.0, (board.rows - 1) * board.square_mm / 2.0, 0);
  tvec = cv::Vec3d(ox_mm, oy_mm, z_mm) - R * centre;
}

}  // namespace calib_test
