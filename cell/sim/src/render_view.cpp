// The simulated line seen through a camera that moves (the camera on the pan/tilt head): the
// belt plane is composed on a canvas at the sprites' scale, then warped into the frame with the
// camera's homography, then the sensor noise is added in the frame.
#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "cell/sim/line.hpp"

namespace cell::sim {
namespace {

constexpr double kWideBeltRowsFactor = 3.0;  // the wide texture: three times the view's height
constexpr double kMaxFootprintMm = 2000.0;   // a view nearly along the belt is cut off here
constexpr double kFreeBeyondMm = 1000.0;     // no head looks this far downstream

// The belt-plane rectangle the frame sees (corners and edge midpoints through the inverse
// homography), grown by `pad_mm`. False when the view does not look at the belt.
bool footprint(const cv::Matx33d& belt_from_image, int w, int h, double pad_mm, cv::Rect2d& out) {
  double x0 = 1e18, y0 = 1e18, x1 = -1e18, y1 = -1e18;
  for (double u : {0.0, w / 2.0, static_cast<double>(w)})
    for (double v : {0.0, h / 2.0, static_cast<double>(h)}) {
      const cv::Vec3d p = belt_from_image * cv::Vec3d(u, v, 1.0);
      if (!(p[2] > 1e-12)) return false;
      x0 = std::min(x0, p[0] / p[2]), x1 = std::max(x1, p[0] / p[2]);
      y0 = std::min(y0, p[1] / p[2]), y1 = std::max(y1, p[1] / p[2]);
    }
  x0 = std::max(x0 - pad_mm, -kMaxFootprintMm), x1 = std::min(x1 + pad_mm, kMaxFootprintMm);
  out = cv::Rect2d(x0, y0 - pad_mm, x1 - x0, y1 - y0 + 2 * pad_mm);
  return out.width > 0;
}

}  // namespace

void Line::render_view(plc_io::TimeNs t, const cv::Matx33d& image_from_belt_mm, cv::Mat& frame) {
  const double ppm = config_.px_per_mm;
  if (!wide_belt_)
    wide_belt_ = std::make_unique<BeltTexture>(
        config_.seed * 7919 + 17, ppm, static_cast<int>(kWideBeltRowsFactor * config_.height_px));
  frame.create(config_.height_px, config_.width_px, CV_8UC1);
  cv::Rect2d area;
  if (!footprint(image_from_belt_mm.inv(), config_.width_px, config_.height_px, 4.0, area)) {
    frame.setTo(0);  // looking at the sky
    return;
  }
  // Canvas: columns from area.x, the wide texture's rows the view sees, [first, first + rows)
  // (texture row r is y = (r - height / 2) / ppm): composing the rows it does not see would be
  // most of the work at home.
  const int height = wide_belt_->height_px();
  const int first = std::clamp(static_cast<int>(std::floor((area.y + height / 2.0 / ppm) * ppm)), 0, height - 1);
  const int last = std::clamp(static_cast<int>(std::ceil((area.y + area.height + height / 2.0 / ppm) * ppm)) + 1, first + 1, height);
  const int rows = last - first;
  const double y_top_mm = (first - height / 2.0) / ppm;
  const int cols = std::max(1, static_cast<int>(std::ceil(area.width * ppm)) + 1);
  const double travel = travel_mm(t);
  std::vector<std::shared_ptr<const Sprite>> held;  // kept alive while the frame is composed
  std::vector<PlacedSprite> placed;
  for (std::size_t i = 0; i < parts_.size(); ++i) {
    const TruthPart& p = parts_[i];
    const double x = p.u_mm + travel;
    if (x - p.length_mm / 2.0 > kFreeBeyondMm) {
      std::lock_guard lock(sprites_mutex_);
      sprites_[i].reset();
      continue;
    }
    if (x - p.length_mm / 2.0 > area.x + area.width) continue;
    if (x + p.length_mm / 2.0 < area.x) break;  // the rest are further upstream
    held.push_back(sprite_of(i));
    placed.push_back({held.back().get(), cv::Point2d((x - area.x) * ppm, (p.y_mm - y_top_mm) * ppm)});
  }
  Optics optics;
  optics.gain = gain_at(t);
  optics.noise_sigma = 0.0;  // added in the frame, after the warp
  optics.motion_blur_px =
      config_.motion_blur ? speed_mm_s(t) * config_.exposure_us * 1e-6 * ppm : 0.0;
  cv::Mat canvas(rows, cols, CV_8UC1);
  // Canvas column c is frame column c + s of the fixed view, s = width / 2 + area.x * ppm.
  const double s = config_.width_px / 2.0 + area.x * ppm;
  compose_frame(*wide_belt_, travel * ppm - s, placed, optics, canvas, first);
  const cv::Matx33d canvas_to_belt(1.0 / ppm, 0, area.x, 0, 1.0 / ppm, y_top_mm, 0, 0, 1);
  cv::Mat warped;
  cv::warpPerspective(canvas, warped, cv::Mat(image_from_belt_mm * canvas_to_belt),
                      frame.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  cv::Mat noisy(frame.size(), CV_32FC1);
  cv::RNG rng(config_.seed * 1000003 + frames_rendered_++);
  rng.fill(noisy, cv::RNG::NORMAL, 0.0, config_.noise_sigma);
  cv::Mat levels;
  warped.convertTo(levels, CV_32FC1);
  levels += noisy;
  levels.convertTo(frame, CV_8UC1);
}

}  // namespace cell::sim
