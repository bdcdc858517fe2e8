#include "cell/tracking/aim_controller.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace cell::tracking {
namespace {

constexpr double kNever = std::numeric_limits<double>::infinity();

double axis_time_s(double d_deg, double v, double a) {
  // Trapezoid from rest to rest; a triangle when the move is too short to reach v.
  if (d_deg <= v * v / a) return 2.0 * std::sqrt(d_deg / a);
  return d_deg / v + v / a;
}

calibration::AimPose to_aim(plc_io::PanTiltPose p) { return {p.pan_deg, p.tilt_deg}; }
plc_io::PanTiltPose to_pose(calibration::AimPose a) { return {a.pan_deg, a.tilt_deg}; }

double distance_deg(plc_io::PanTiltPose a, plc_io::PanTiltPose b) {
  return std::max(std::abs(a.pan_deg - b.pan_deg), std::abs(a.tilt_deg - b.tilt_deg));
}

}  // namespace

const char* to_string(AimLaw v) {
  return v == AimLaw::predictive ? "predictive" : "region_division";
}
const char* to_string(TargetRule v) {
  return v == TargetRule::largest ? "largest" : "longest_window";
}
const char* to_string(Arrangement v) {
  return v == Arrangement::follow_camera ? "follow_camera" : "inspection_on_head";
}
const char* to_string(HeadState v) {
  switch (v) {
    case HeadState::idle: return "idle";
    case HeadState::following: return "following";
    case HeadState::returning: return "returning";
    case HeadState::fault: return "fault";
  }
  return "unknown";
}
const char* to_string(FollowEnd v) {
  switch (v) {
    case FollowEnd::none: return "none";
    case FollowEnd::end_of_reach: return "end_of_reach";
    case FollowEnd::inspection: return "inspection";
    case FollowEnd::lost: return "lost";
    case FollowEnd::fault: return "fault";
  }
  return "unknown";
}

double AimStats::error_rms_px() const {
  return error_frames == 0 ? 0.0 : std::sqrt(error_sum_sq_px2 / static_cast<double>(error_frames));
}

double AimStats::inside_share() const { return follow_s > 0 ? inside_tolerance_s / follow_s : 0.0; }

AimController::AimController(AimConfig config, const calibration::HeadGeometry& head)
    : config_(config), head_(head) {
  // The farthest belt x on the centre line the head can centre, by bisection from home.
  const auto home_aim = head_.to_belt(head_.pose(config_.home.pan_deg, config_.home.tilt_deg),
                                      {head.cx_px, head.cy_px});
  double lo = home_aim ? home_aim->x : 0.0, hi = lo + 5000.0;
  calibration::AimPose from = to_aim(config_.home);
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo + hi);
    const auto a = head_.aim_at({mid, 0.0}, from);
    if (a && config_.limits.contains(to_pose(*a))) {
      lo = mid;
      from = *a;
    } else {
      hi = mid;
    }
  }
  reach_end_x_mm_ = lo;
  back_from_reach_s_ = return_time_s(to_pose(from));
}

double AimController::return_time_s(plc_io::PanTiltPose from) const {
  const double v = config_.limits.max_speed_deg_s, a = config_.limits.max_accel_deg_s2;
  return config_.head_lag_s +
         std::max(axis_time_s(std::abs(from.pan_deg - config_.home.pan_deg), v, a),
                  axis_time_s(std::abs(from.tilt_deg - config_.home.tilt_deg), v, a));
}

double AimController::time_left_s(const AimInput& in) const {
  if (config_.arrangement == Arrangement::follow_camera) return kNever;
  if (in.inspection_pending) return 0.0;
  if (!in.next_entry_travel_mm) return kNever;
  const double remaining = *in.next_entry_travel_mm - in.travel_mm;
  if (remaining <= 0) return 0.0;
  return in.speed_mm_s > 1e-9 ? remaining / in.speed_mm_s : kNever;
}

bool AimController::in_view(const AimInput& in, const AimPart& p) const {
  const auto px = head_.to_pixel(head_.pose(in.pose.pan_deg, in.pose.tilt_deg),
                                 {p.u_mm + in.travel_mm, p.y_mm});
  return px && px->x >= 0 && px->y >= 0 && px->x < config_.image_width_px &&
         px->y < config_.image_height_px;
}

std::optional<AimController::Follow> AimController::choose(const AimInput& in,
                                                           double time_left) const {
  if (in.speed_mm_s <= 1e-9) return std::nullopt;  // a stopped belt: nothing to follow
  // The head must be home again by the deadline, from as far as the end of its reach.
  const double cap = time_left - back_from_reach_s_ - config_.return_margin_s;
  const AimPart* best = nullptr;
  double best_key = -kNever, best_window = 0.0;
  for (const AimPart& p : in.accepted) {
    if (!in_view(in, p)) continue;
    const double window = std::min((reach_end_x_mm_ - (p.u_mm + in.travel_mm)) / in.speed_mm_s, cap);
    if (window < config_.min_follow_s) continue;
    const double key = config_.rule == TargetRule::largest ? p.length_mm * p.width_mm : window;
    if (key > best_key || (key == best_key && window > best_window)) {
      best = &p;
      best_key = key;
      best_window = window;
    }
  }
  if (best == nullptr) return std::nullopt;
  return Follow{best->seq, best->u_mm, best->y_mm, in.t_s};
}

void AimController::end_follow(FollowEnd why, AimOutput& out) {
  if (!follow_) return;
  out.ended = why;
  if (why == FollowEnd::end_of_reach) ++stats_.followed_to_end_of_reach;
  if (why == FollowEnd::inspection) ++stats_.ended_for_inspection;
  if (why == FollowEnd::lost) ++stats_.lost;
  follow_.reset();
}

void AimController::correct(const AimInput& in) {
  if (!in.sighting || in.sighting->seq != follow_->seq) return;
  const auto seen = head_.to_belt(head_.pose(in.pose.pan_deg, in.pose.tilt_deg),
                                  {in.sighting->x_px, in.sighting->y_px});
  if (!seen) return;
  const double k = config_.correction_gain;
  follow_->u_mm += k * (seen->x - in.travel_mm - follow_->u_mm);
  follow_->y_mm += k * (seen->y - follow_->y_mm);
  follow_->last_seen_s = in.t_s;
}

std::optional<calibration::AimPose> AimController::aim(double x_mm, double y_mm,
                                                       plc_io::PanTiltPose from) const {
  const auto a = head_.aim_at({x_mm, y_mm}, to_aim(from));
  if (!a || !config_.limits.contains(to_pose(*a))) return std::nullopt;
  return a;
}

void AimController::emit(const plc_io::PanTiltCommand& c, AimOutput& out) {
  out.command = c;
  last_command_ = c;
}

void AimController::go_home(const AimInput& in, AimOutput& out) {
  const bool sent = last_command_ && distance_deg(last_command_->target, config_.home) < 1e-9;
  if (!sent) emit({config_.home, 0.0, 0.0}, out);
  state_ = distance_deg(in.pose, config_.home) <= config_.settle_deg ? HeadState::idle
                                                                       : HeadState::returning;
}

// Where the part will be at the next exposure, and the speed that arrives there in time.
void AimController::predictive(const AimInput& in, AimOutput& out) {
  const double lead_s = period_s_;
  const double x_next = follow_->u_mm + in.travel_mm + in.speed_mm_s * lead_s;
  const auto a = aim(x_next, follow_->y_mm, in.pose);
  if (!a) {
    end_follow(FollowEnd::end_of_reach, out);
    return;
  }
  const double move_s = std::max(lead_s - config_.head_lag_s, 0.25 * lead_s);
  const auto speed = [&](double to, double from, double last) {
    const double want = std::min(std::abs(to - from) / move_s, config_.limits.max_speed_deg_s);
    const double step = config_.limits.max_accel_deg_s2 * period_s_;  // speed change per update
    return std::max(std::clamp(want, last - step, last + step), 1e-3);
  };
  const double last_pan = last_command_ ? last_command_->pan_speed_deg_s : 0.0;
  const double last_tilt = last_command_ ? last_command_->tilt_speed_deg_s : 0.0;
  emit({to_pose(*a), speed(a->pan_deg, in.pose.pan_deg, last_pan),
        speed(a->tilt_deg, in.pose.tilt_deg, last_tilt)},
       out);
}

// Seed 000: the frame is tiled by rectangles the size of the tolerance area, one of them centred
// on the image centre. Inside it the head holds; in another, one discrete move (a whole number of
// rectangles along each axis) brings that rectangle into the tolerance area's place.
void AimController::region_division(const AimInput& in, AimOutput& out) {
  if (!aim(follow_->u_mm + in.travel_mm, follow_->y_mm, in.pose)) {
    end_follow(FollowEnd::end_of_reach, out);
    return;
  }
  if (!out.error_x_px) return;
  if (last_command_ && distance_deg(in.pose, last_command_->target) > config_.settle_deg) return;
  const double cell_w = config_.tolerance_fraction * config_.image_width_px;
  const double cell_h = config_.tolerance_fraction * config_.image_height_px;
  const double nx = std::round(*out.error_x_px / cell_w), ny = std::round(*out.error_y_px / cell_h);
  if (nx == 0 && ny == 0) return;
  const auto& g = head_.geometry();
  const auto a = head_.aim_at_pixel(to_aim(in.pose), {g.cx_px + nx * cell_w, g.cy_px + ny * cell_h});
  if (!a) return;
  emit({config_.limits.clamp(to_pose(*a)), 0.0, 0.0}, out);
}

// The followed part's offset from the image centre: seen, else predicted from its belt coordinate.
void AimController::measure(const AimInput& in, AimOutput& out) {
  const auto& g = head_.geometry();
  std::optional<cv::Point2d> px;
  if (in.sighting && in.sighting->seq == follow_->seq) {
    px = cv::Point2d(in.sighting->x_px, in.sighting->y_px);
  } else {
    px = head_.to_pixel(head_.pose(in.pose.pan_deg, in.pose.tilt_deg),
                        {follow_->u_mm + in.travel_mm, follow_->y_mm});
  }
  if (!px) return;
  out.error_x_px = px->x - g.cx_px;
  out.error_y_px = px->y - g.cy_px;
  out.inside_tolerance =
      std::abs(*out.error_x_px) <= config_.tolerance_fraction * config_.image_width_px / 2.0 &&
      std::abs(*out.error_y_px) <= config_.tolerance_fraction * config_.image_height_px / 2.0;
}

// One measured frame into the table; the interval it ends (dt of follow time) counts inside when
// the frame is.
void AimController::note_error(const AimOutput& out, double dt) {
  if (!out.error_x_px) return;
  const double e2 = *out.error_x_px * *out.error_x_px + *out.error_y_px * *out.error_y_px;
  stats_.error_sum_sq_px2 += e2;
  stats_.error_max_px = std::max(stats_.error_max_px, std::sqrt(e2));
  ++stats_.error_frames;
  if (out.inside_tolerance) stats_.inside_tolerance_s += dt;
}

AimOutput AimController::update(const AimInput& in) {
  AimOutput out;
  const double dt = last_t_s_ ? std::clamp(in.t_s - *last_t_s_, 0.0, 1.0) : 0.0;
  if (dt > 0) period_s_ = dt;
  last_t_s_ = in.t_s;
  if (!in.head_ok) {
    if (follow_) stats_.follow_s += dt;
    end_follow(FollowEnd::fault, out);
    state_ = HeadState::fault;
    last_command_.reset();  // send home again once the head answers
    out.state = state_;
    return out;
  }
  const double time_left = time_left_s(in);
  if (follow_) {
    stats_.follow_s += dt;
    const bool present = std::any_of(in.accepted.begin(), in.accepted.end(),
                                     [&](const AimPart& p) { return p.seq == follow_->seq; });
    if (present) correct(in);
    // Without a head camera's sightings (lost_after_s 0) the follow is fed forward to its end.
    if (!present || (config_.lost_after_s > 0 && in.t_s - follow_->last_seen_s > config_.lost_after_s)) {
      end_follow(FollowEnd::lost, out);
    } else {
      // Measured before the follow may end for inspection: this frame shows where the part was at
      // the end of the interval just followed, which follow_s has counted (unmeasured, the last
      // interval of every follow ended for inspection counted as outside).
      measure(in, out);
      note_error(out, dt);
      if (time_left <= return_time_s(in.pose) + config_.return_margin_s + period_s_)
        end_follow(FollowEnd::inspection, out);
    }
  }
  // A new follow starts from home only: a head still swinging back would carry its speed into
  // the new follow and lose the part it just chose.
  const bool at_home = distance_deg(in.pose, config_.home) <= config_.settle_deg;
  if (!follow_ && out.ended == FollowEnd::none && at_home) {
    follow_ = choose(in, time_left);
    if (follow_) {
      ++stats_.follows;
      measure(in, out);
      note_error(out, 0.0);  // where the head waited: no follow time yet
    }
  }
  if (follow_) {
    state_ = HeadState::following;
    out.target_seq = follow_->seq;
    if (config_.law == AimLaw::predictive) {
      predictive(in, out);
    } else {
      region_division(in, out);
    }
  }
  if (!follow_) {
    out.target_seq.reset();
    go_home(in, out);
  }
  out.state = state_;
  return out;
}

}  // namespace cell::tracking
