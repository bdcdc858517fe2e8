#include "plc_io/pan_tilt_servo.hpp"

#include <algorithm>
#include <cmath>

namespace plc_io {

double ServoAxis::us_from_deg(double deg) const {
  return min_us + (deg - deg_at_min_us) / (deg_at_max_us - deg_at_min_us) * (max_us - min_us);
}

double ServoAxis::deg_from_us(double us) const {
  return deg_at_min_us + (us - min_us) / (max_us - min_us) * (deg_at_max_us - deg_at_min_us);
}

double ServoAxis::lowest_deg() const { return std::min(deg_at_min_us, deg_at_max_us); }
double ServoAxis::highest_deg() const { return std::max(deg_at_min_us, deg_at_max_us); }

bool ServoAxis::reaches(double deg) const {
  const double us = us_from_deg(deg);
  return us >= min_us - 1e-9 && us <= max_us + 1e-9;
}

std::string validate(const ServoAxis& a, const std::string& key) {
  if (a.channel < 0 || a.channel > 23) return key + ".channel: 0..23";
  if (!(a.min_us >= kServoMinPulseUs && a.max_us <= kServoMaxPulseUs && a.min_us < a.max_us))
    return key + ".min_us/max_us: within 500..2400 us, min below max";
  if (!(std::abs(a.deg_at_max_us - a.deg_at_min_us) > 1.0))
    return key + ".deg_at_min_us/deg_at_max_us: the end points must be over a degree apart";
  if (!(a.speed_deg_s > 0)) return key + ".speed_deg_s: > 0";
  return "";
}

PanTiltLimits servo_limits(const PanTiltLimits& wanted, const ServoAxis& pan, const ServoAxis& tilt) {
  PanTiltLimits l = wanted;
  l.pan_min_deg = std::max(l.pan_min_deg, pan.lowest_deg());
  l.pan_max_deg = std::min(l.pan_max_deg, pan.highest_deg());
  l.tilt_min_deg = std::max(l.tilt_min_deg, tilt.lowest_deg());
  l.tilt_max_deg = std::min(l.tilt_max_deg, tilt.highest_deg());
  l.max_speed_deg_s = std::min({l.max_speed_deg_s, pan.speed_deg_s, tilt.speed_deg_s});
  return l;
}

void ServoSlew::start(TimeNs now, double target_deg, double speed_deg_s) {
  from_deg_ = at(now);
  since_ = now;
  target_deg_ = target_deg;
  speed_ = std::max(speed_deg_s, 1e-6);
}

double ServoSlew::at(TimeNs now) const {
  const double moved = speed_ * s_from_ns(std::max<TimeNs>(now - since_, 0));
  const double d = target_deg_ - from_deg_;
  return std::abs(d) <= moved ? target_deg_ : from_deg_ + std::copysign(moved, d);
}

}  // namespace plc_io
