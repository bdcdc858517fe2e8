#pragma once
// The reject arm's output (a GPIO line, a remote Modbus coil, or the simulator's arm).
// The actuation thread calls pulse() at the scheduled time; the device drives the output active
// for `length_ns` and back to its safe (inactive) level.
#include "plc_io/clock.hpp"
#include "plc_io/device.hpp"

namespace plc_io {

class RejectOutput : public Device {
 public:
  // `now` is the clock's time at the call, so a twin can place the arm's motion in belt time.
  virtual IoStatus pulse(TimeNs now, TimeNs length_ns) = 0;
};

}  // namespace plc_io
