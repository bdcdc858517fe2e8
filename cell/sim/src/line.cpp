#include "cell/sim/line.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include <opencv2/imgproc.hpp>

namespace cell::sim {
namespace {

constexpr double kViewMarginMm = 2.0;  // parts are rendered a little before they enter the frame

std::vector<Defect> defects_of(Product p) {
  if (p == Product::gear) {
    return {Defect::gear_missing_tooth, Defect::gear_notch, Defect::gear_crack,
            Defect::gear_short_shot};
  }
  return {Defect::can_dent, Defect::can_torn_label, Defect::can_missing_label,
          Defect::can_wrong_label};
}

}  // namespace

double field_of_view_x_mm(const LineConfig& c) { return c.width_px / c.px_per_mm; }

double auto_frame_rate_hz(const LineConfig& c) {
  constexpr double kWholeViews = 4.0;
  const double free_travel_mm = field_of_view_x_mm(c) - nominal_size(c.product).along_mm;
  const double needed = kWholeViews * c.belt_speed_mm_s / std::max(free_travel_mm, 1.0);
  return std::max(10.0, std::ceil(needed));
}

Line::Line(LineConfig config)
    : config_(config),
      frame_rate_hz_(config.frame_rate_hz > 0 ? config.frame_rate_hz : auto_frame_rate_hz(config)),
      belt_(config.seed * 7919 + 17, config.px_per_mm, config.height_px) {
  lay_out_parts();
}

void Line::lay_out_parts() {
  std::mt19937_64 rng(config_.seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const PartSizeMm size = nominal_size(config_.product);
  const double fov_x = field_of_view_x_mm(config_);
  const double fov_y = config_.height_px / config_.px_per_mm;
  // Parts stay clear of the lateral edges of the view by a little more than a template ring.
  const double y_span = std::max(0.0, fov_y / 2.0 - size.across_mm / 2.0 - 8.0);
  const auto defects = defects_of(config_.product);

  // Longest extent along the belt a part can have at its angle (cans turn by at most 3 degrees).
  const double max_length_mm = config_.product == Product::gear
                                   ? size.along_mm
                                   : size.along_mm + size.across_mm * std::sin(3.0 * std::numbers::pi / 180.0);
  // The first part's trailing edge starts just upstream of the view; each next one further up.
  double u = -fov_x / 2.0 - kViewMarginMm - size.along_mm / 2.0;
  parts_.reserve(static_cast<std::size_t>(config_.parts));
  for (int i = 0; i < config_.parts; ++i) {
    TruthPart p;
    p.index = static_cast<std::uint64_t>(i);
    p.look.product = config_.product;
    p.look.seed = rng();
    p.look.angle_deg = config_.product == Product::gear ? unit(rng) * 360.0 - 180.0
                                                        : (unit(rng) * 2.0 - 1.0) * 3.0;
    if (unit(rng) < config_.defect_rate) {
      p.look.defect = defects[rng() % defects.size()];
    }
    p.u_mm = u;
    p.y_mm = (unit(rng) * 2.0 - 1.0) * y_span;
    // Extent along the belt at its angle (the length used for spacing and for which part stands
    // in front of the arm). A gear is round; a can is near a rectangle from above.
    const double a = p.look.angle_deg * std::numbers::pi / 180.0;
    p.length_mm = config_.product == Product::gear
                      ? size.along_mm
                      : size.along_mm * std::abs(std::cos(a)) + size.across_mm * std::abs(std::sin(a));
    parts_.push_back(p);
    const double gap = config_.gap_min_mm + unit(rng) * (config_.gap_max_mm - config_.gap_min_mm);
    u -= p.length_mm / 2.0 + gap + max_length_mm / 2.0;
  }
  sprites_.resize(parts_.size());
  leading_offsets_mm_.resize(parts_.size());
}

double Line::travel_mm(plc_io::TimeNs t) const {
  const double ts = plc_io::s_from_ns(t);
  double travel = 0.0, from_s = 0.0, speed = config_.belt_speed_mm_s;
  for (const SpeedChange& c : config_.speed_changes) {
    if (c.at_s >= ts) break;
    travel += speed * (c.at_s - from_s);
    from_s = c.at_s;
    speed = c.speed_mm_s;
  }
  return travel + speed * (ts - from_s);
}

double Line::speed_mm_s(plc_io::TimeNs t) const {
  double speed = config_.belt_speed_mm_s;
  for (const SpeedChange& c : config_.speed_changes)
    if (c.at_s <= plc_io::s_from_ns(t)) speed = c.speed_mm_s;
  return speed;
}

// The first time the belt has travelled `travel_mm` (the inverse of travel_mm()); 0 if never.
plc_io::TimeNs Line::time_at_travel(double travel_mm) const {
  double travel = 0.0, from_s = 0.0, speed = config_.belt_speed_mm_s;
  for (const SpeedChange& c : config_.speed_changes) {
    const double reached = travel + speed * (c.at_s - from_s);
    if (reached >= travel_mm && speed > 0) break;
    travel = reached;
    from_s = c.at_s;
    speed = c.speed_mm_s;
  }
  if (speed <= 0) return plc_io::ns_from_s(from_s);  // it ends stopped: the run ends there
  return plc_io::ns_from_s(from_s + (travel_mm - travel) / speed);
}

plc_io::TimeNs Line::end_time() const {
  if (parts_.empty()) return 0;
  const TruthPart& last = parts_.back();
  return time_at_travel(config_.arm_x_mm - (last.u_mm - last.length_mm / 2.0) + 20.0);
}

double Line::gain_at(plc_io::TimeNs t) const {
  const double phase = 2.0 * std::numbers::pi * plc_io::s_from_ns(t) / config_.gain_period_s;
  return config_.exposure_scale * (1.0 + config_.gain_drift * std::sin(phase));
}

std::shared_ptr<const Sprite> Line::sprite_of(std::size_t index) {
  {
    std::lock_guard lock(sprites_mutex_);
    if (sprites_[index]) return sprites_[index];
  }
  auto made = std::make_shared<const Sprite>(render_part(parts_[index].look, config_.px_per_mm));
  // Where the part's leading (downstream) edge sits, from its centre: read off the rendered
  // silhouette, so a rounded or turned part is measured as the arm meets it.
  int last = -1;
  for (int x = made->alpha.cols - 1; x >= 0 && last < 0; --x) {
    if (cv::countNonZero(made->alpha.col(x) >= 128) > 0) last = x;
  }
  const double offset =
      last < 0 ? parts_[index].length_mm / 2.0 : (last + 0.5 - made->center_px.x) / config_.px_per_mm;
  std::lock_guard lock(sprites_mutex_);
  leading_offsets_mm_[index] = offset;
  if (!sprites_[index]) sprites_[index] = std::move(made);  // else another thread made the same one
  return sprites_[index];
}

bool Line::gone_downstream(const TruthPart& p, double travel_mm) const {
  return p.u_mm + travel_mm - p.length_mm / 2.0 > field_of_view_x_mm(config_) / 2.0 + kViewMarginMm;
}

bool Line::still_upstream(const TruthPart& p, double travel_mm) const {
  return p.u_mm + travel_mm + p.length_mm / 2.0 < -field_of_view_x_mm(config_) / 2.0 - kViewMarginMm;
}

std::size_t Line::prepare_sprites(plc_io::TimeNs from, plc_io::TimeNs until) {
  const double from_travel = travel_mm(from), until_travel = travel_mm(until);
  std::size_t made = 0;
  for (;;) {
    std::size_t i = 0;
    {
      std::lock_guard lock(sprites_mutex_);
      while (first_unprepared_ < parts_.size() && gone_downstream(parts_[first_unprepared_], from_travel))
        ++first_unprepared_;
      if (first_unprepared_ >= parts_.size() || still_upstream(parts_[first_unprepared_], until_travel)) return made;
      i = first_unprepared_++;
      if (sprites_[i]) continue;
    }
    sprite_of(i);
    ++made;
  }
}

void Line::render(plc_io::TimeNs t, cv::Mat& frame, std::optional<ViewBandMm> hidden) {
  frame.create(config_.height_px, config_.width_px, CV_8UC1);
  const double travel = travel_mm(t);
  const double ppm = config_.px_per_mm;
  std::vector<std::shared_ptr<const Sprite>> held;  // kept alive while the frame is composed
  std::vector<PlacedSprite> placed;
  for (std::size_t i = 0; i < parts_.size(); ++i) {
    const TruthPart& p = parts_[i];
    if (gone_downstream(p, travel)) {
      std::lock_guard lock(sprites_mutex_);
      sprites_[i].reset();  // gone downstream: free its sprite
      continue;
    }
    if (still_upstream(p, travel)) break;  // the rest are further upstream
    const double x = p.u_mm + travel;
    if (hidden && hidden->reaches(x, p.length_mm)) continue;
    const cv::Point2d centre(config_.width_px / 2.0 + x * ppm, config_.height_px / 2.0 + p.y_mm * ppm);
    held.push_back(sprite_of(i));
    placed.push_back({held.back().get(), centre});
  }
  Optics optics;
  optics.gain = gain_at(t);
  optics.noise_sigma = config_.noise_sigma;
  optics.motion_blur_px =
      config_.motion_blur ? speed_mm_s(t) * config_.exposure_us * 1e-6 * ppm : 0.0;
  optics.noise_seed = config_.seed * 1000003 + frames_rendered_++;
  compose_frame(belt_, travel * ppm, placed, optics, frame);
}

double Line::leading_offset_mm(std::size_t index) {
  {
    std::lock_guard lock(sprites_mutex_);
    if (leading_offsets_mm_[index]) return *leading_offsets_mm_[index];
  }
  sprite_of(index);  // a part struck that was never in view: its sprite is made now, once
  std::lock_guard lock(sprites_mutex_);
  return *leading_offsets_mm_[index];
}

std::size_t Line::strike_count() const {
  std::lock_guard lock(strikes_mutex_);
  return strikes_.size();
}

std::optional<ArmStrike> Line::strike_at(std::size_t index) const {
  std::lock_guard lock(strikes_mutex_);
  if (index >= strikes_.size()) return std::nullopt;
  return strikes_[index];
}

void Line::strike(plc_io::TimeNs command_time) {
  ArmStrike s;
  s.command_time = command_time;
  s.strike_time = command_time + plc_io::ns_from_ms(config_.arm_latency_ms);
  const double travel = travel_mm(s.strike_time);
  // The part in front of the arm: the one whose leading edge is nearest the arm, if it is within
  // one part length of it.
  double best = 1e18;
  for (std::size_t i = 0; i < parts_.size(); ++i) {
    const TruthPart& p = parts_[i];
    if (std::abs(p.u_mm + travel - config_.arm_x_mm) > 2.0 * p.length_mm) continue;
    const double error = p.u_mm + travel + leading_offset_mm(i) - config_.arm_x_mm;
    if (std::abs(error) < std::abs(best)) {
      best = error;
      s.part_index = p.index;
    }
  }
  if (std::abs(best) > nominal_size(config_.product).along_mm) s.part_index.reset();
  s.position_error_mm = s.part_index ? best : 0.0;
  std::lock_guard lock(strikes_mutex_);
  strikes_.push_back(s);
}

}  // namespace cell::sim
