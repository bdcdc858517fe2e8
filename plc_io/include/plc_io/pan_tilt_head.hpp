#pragma once
// The camera's pan/tilt head (Pelco-D serial, hobby servos through a Maestro or Linux PWM, or the
// simulator's head). Angles are the cell's: degrees of the head's calibrated axes, 0/0 where the
// calibration says (each driver's config maps them onto its wire units).
#include <cmath>

#include "plc_io/clock.hpp"
#include "plc_io/device.hpp"

namespace plc_io {

struct PanTiltPose {
  double pan_deg = 0.0;
  double tilt_deg = 0.0;
};

// What the head can do: the reach of each axis and its dynamics (per axis, both alike).
struct PanTiltLimits {
  double pan_min_deg = -45.0, pan_max_deg = 45.0;
  double tilt_min_deg = -30.0, tilt_max_deg = 30.0;
  double max_speed_deg_s = 500.0;     // MG996R class: 60 deg in 0.12 s
  double max_accel_deg_s2 = 5000.0;

  bool contains(PanTiltPose p) const {
    return p.pan_deg >= pan_min_deg && p.pan_deg <= pan_max_deg && p.tilt_deg >= tilt_min_deg &&
           p.tilt_deg <= tilt_max_deg;
  }
  PanTiltPose clamp(PanTiltPose p) const {
    return {std::fmin(std::fmax(p.pan_deg, pan_min_deg), pan_max_deg),
            std::fmin(std::fmax(p.tilt_deg, tilt_min_deg), tilt_max_deg)};
  }
};

// Go to `target`, each axis at most at its speed (0 = the head's max; a head without speed
// control moves at its own rate and says so in its docs).
struct PanTiltCommand {
  PanTiltPose target;
  double pan_speed_deg_s = 0.0;
  double tilt_speed_deg_s = 0.0;
};

class PanTiltHead : public Device {
 public:
  // A target outside limits() is refused (IoCode::config) and not sent.
  virtual IoStatus command(TimeNs now, const PanTiltCommand& c) = 0;
  // The pose the head is at (measured, or modelled from its slew rate) at `now`. A head that stops
  // answering returns IoCode::timeout; the loop raises the head fault.
  virtual IoStatus pose(TimeNs now, PanTiltPose& out) = 0;
  virtual const PanTiltLimits& limits() const = 0;
};

}  // namespace plc_io
