#pragma once
// Hobby servos (MG996R class) as the two axes of a pan/tilt head: 50 Hz frames of 500-2400 us
// pulses over about 180 degrees, about 0.12 s per 60 degrees unloaded, a few degrees of dead band
// and backlash. Each unit is calibrated: the pulse widths at its two usable end points and the
// head angle each gives. A pulse beyond the end points is refused, never sent.
#include <string>

#include "plc_io/clock.hpp"
#include "plc_io/pan_tilt_head.hpp"

namespace plc_io {

inline constexpr double kServoMinPulseUs = 500.0;   // MG996R class datasheet range
inline constexpr double kServoMaxPulseUs = 2400.0;

struct ServoAxis {
  int channel = 0;              // controller channel (Maestro) or PWM channel (pwmchip)
  double min_us = 500.0;        // calibrated end points of this unit
  double max_us = 2400.0;
  double deg_at_min_us = -90.0;  // the head angle at each end point (may run either way)
  double deg_at_max_us = 90.0;
  double speed_deg_s = 500.0;    // 60 deg in 0.12 s

  double us_from_deg(double deg) const;
  double deg_from_us(double us) const;
  double lowest_deg() const;
  double highest_deg() const;
  bool reaches(double deg) const;  // within the calibrated end points
};

// Empty when valid; else what is wrong, prefixed with `key`.
std::string validate(const ServoAxis& a, const std::string& key);

// The head's limits narrowed to what the two servos' calibrated end points reach.
PanTiltLimits servo_limits(const PanTiltLimits& wanted, const ServoAxis& pan, const ServoAxis& tilt);

// Where a servo without feedback is, modelled: it slews at a constant speed from where it was
// towards the last target.
class ServoSlew {
 public:
  void start(TimeNs now, double target_deg, double speed_deg_s);
  void place(double deg) { from_deg_ = target_deg_ = deg; }
  double at(TimeNs now) const;
  double target() const { return target_deg_; }

 private:
  TimeNs since_ = 0;
  double from_deg_ = 0.0, target_deg_ = 0.0, speed_ = 1.0;
};

}  // namespace plc_io
