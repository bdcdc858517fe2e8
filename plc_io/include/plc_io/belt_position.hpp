#pragma once
// Belt travel in millimetres since start: from an encoder (GPIO quadrature, a Modbus counter
// register) or from a configured speed times time. Monotonic while the belt runs forward.
#include "plc_io/clock.hpp"
#include "plc_io/device.hpp"

namespace plc_io {

struct BeltSample {
  double travel_mm = 0.0;   // belt travel since start at `time`
  double speed_mm_s = 0.0;  // current estimate
  TimeNs time = 0;
};

class BeltPosition : public Device {
 public:
  virtual IoStatus read(TimeNs now, BeltSample& out) = 0;
};

}  // namespace plc_io
