#pragma once
// The camera's pan/tilt head (Pelco-D serial, servo PWM, Modbus, or the simulator's head).
#include "plc_io/clock.hpp"
#include "plc_io/device.hpp"

namespace plc_io {

struct PanTiltPose {
  double pan_deg = 0.0;
  double tilt_deg = 0.0;
};

class PanTiltHead : public Device {
 public:
  virtual IoStatus command(TimeNs now, PanTiltPose target) = 0;
  // The pose the head is at (measured, or modelled from its slew rate) at `now`.
  virtual IoStatus pose(TimeNs now, PanTiltPose& out) = 0;
};

}  // namespace plc_io
