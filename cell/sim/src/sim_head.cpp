#include "cell/sim/sim_head.hpp"

#include <algorithm>
#include <cmath>

namespace cell::sim {

using plc_io::IoCode;
using plc_io::IoStatus;

namespace {
constexpr plc_io::TimeNs kStepNs = 250'000;  // integration step: 0.25 ms
}

SimPanTiltHead::SimPanTiltHead(SimHeadConfig config, const calibration::HeadGeometry& geometry)
    : config_(config), model_(geometry) {
  pan_.pos = pan_.target = config_.start.pan_deg;
  tilt_.pos = tilt_.target = config_.start.tilt_deg;
}

IoStatus SimPanTiltHead::open() {
  open_ = true;
  return IoStatus::success();
}

bool SimPanTiltHead::silent(plc_io::TimeNs t) const {
  const double s = plc_io::s_from_ns(t);
  return config_.silent_from_s >= 0 && s >= config_.silent_from_s &&
         s < config_.silent_from_s + config_.silent_for_s;
}

// Towards the target at most at min(commanded, max) speed, braking in time (v^2 = 2 a d).
void SimPanTiltHead::step(Axis& a, double dt) const {
  const double vmax = config_.limits.max_speed_deg_s, amax = config_.limits.max_accel_deg_s2;
  const double e = a.target - a.pos;
  const double cap = a.speed > 0 ? std::min(a.speed, vmax) : vmax;
  const double want = std::copysign(std::min(cap, std::sqrt(2.0 * amax * std::abs(e))), e);
  a.vel += std::clamp(want - a.vel, -amax * dt, amax * dt);
  a.pos += a.vel * dt;
  // Within a thousandth of a degree and slow: there (a real head resolves a hundredth).
  if (std::abs(a.target - a.pos) < 1e-3 && std::abs(a.vel) <= 2.0 * amax * dt) {
    a.pos = a.target;
    a.vel = 0.0;
  }
}

void SimPanTiltHead::advance(plc_io::TimeNs t) {
  while (now_ + kStepNs <= t) {
    now_ += kStepNs;
    while (!pending_.empty() && pending_.front().first <= now_) {
      const plc_io::PanTiltCommand& c = pending_.front().second;
      pan_.target = c.target.pan_deg, pan_.speed = c.pan_speed_deg_s;
      tilt_.target = c.target.tilt_deg, tilt_.speed = c.tilt_speed_deg_s;
      pending_.pop_front();
    }
    if (silent(now_)) {  // a dead head holds still
      pan_.vel = tilt_.vel = 0.0;
      continue;
    }
    const double dt = plc_io::s_from_ns(kStepNs);
    step(pan_, dt);
    step(tilt_, dt);
  }
}

IoStatus SimPanTiltHead::command(plc_io::TimeNs now, const plc_io::PanTiltCommand& c) {
  if (!open_) return IoStatus::fail(IoCode::not_open, "sim-pan-tilt: command before open");
  if (!config_.limits.contains(c.target))
    return IoStatus::fail(IoCode::config, "sim-pan-tilt: target outside the head's limits");
  std::lock_guard lock(mutex_);
  advance(now);
  if (silent(now)) return IoStatus::fail(IoCode::timeout, "sim-pan-tilt: no answer (injected)");
  pending_.push_back({now + plc_io::ns_from_ms(config_.lag_ms), c});
  return IoStatus::success();
}

IoStatus SimPanTiltHead::pose(plc_io::TimeNs now, plc_io::PanTiltPose& out) {
  if (!open_) return IoStatus::fail(IoCode::not_open, "sim-pan-tilt: pose before open");
  std::lock_guard lock(mutex_);
  advance(now);
  if (silent(now)) return IoStatus::fail(IoCode::timeout, "sim-pan-tilt: no answer (injected)");
  out = {pan_.pos, tilt_.pos};
  return IoStatus::success();
}

plc_io::PanTiltPose SimPanTiltHead::true_pose(plc_io::TimeNs t) {
  std::lock_guard lock(mutex_);
  advance(t);
  return {pan_.pos, tilt_.pos};
}

cv::Matx33d SimPanTiltHead::image_from_belt(plc_io::TimeNs t) {
  const plc_io::PanTiltPose p = true_pose(t);
  return model_.image_from_belt(model_.pose(p.pan_deg, p.tilt_deg));
}

}  // namespace cell::sim
