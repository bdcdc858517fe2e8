#pragma once
// The reject confirmation sensor (on the arm, or at the reject bin): it sees each reject that
// really happened. A GPIO edge input, a discrete input on remote Modbus I/O, or the simulator's
// sensor implement it; the cell matches its edges to the pulses it fired (RejectConfirmWatcher).
#include <vector>

#include "plc_io/clock.hpp"
#include "plc_io/device.hpp"

namespace plc_io {

class ConfirmInput : public Device {
 public:
  // Appends the time of each activation seen since the last call, up to `now`, in order.
  virtual IoStatus poll(TimeNs now, std::vector<TimeNs>& edges) = 0;
};

}  // namespace plc_io
