#pragma once
// The reject arm's output (a GPIO line, a remote Modbus coil, or the simulator's arm).
// The actuation thread calls pulse() at the scheduled time; the device drives the output to its
// reject level for `length_ns` and back to its resting level.
#include "plc_io/clock.hpp"
#include "plc_io/device.hpp"

namespace plc_io {

// How the reject actuator is wired, which decides what a dead cell does to the parts:
//  - to_reject: the output is energised only for a reject pulse (a valve, a pusher). A dead
//    process, a cut cable or a lost supply leaves it de-energised, and every part then passes.
//  - to_pass: a gate or diverter held energised (open for good parts) while the cell runs, and
//    dropped for the pulse. A dead process, a cut cable or a lost supply drops it: every part is
//    rejected until the cell is back.
// De-energised is always the safe level: open() drives the resting level, close() leaves the
// output de-energised, and when the process dies the kernel (GPIO) or the remote I/O's own
// watchdog (Modbus coils) must leave it de-energised too.
enum class Energise { to_reject, to_pass };

struct OutputLevels {
  bool resting = false;  // energised between pulses
  bool reject = true;    // energised during a pulse
};

constexpr OutputLevels levels_of(Energise e) {
  return e == Energise::to_pass ? OutputLevels{true, false} : OutputLevels{false, true};
}

class RejectOutput : public Device {
 public:
  // `now` is the clock's time at the call, so a twin can place the arm's motion in belt time.
  virtual IoStatus pulse(TimeNs now, TimeNs length_ns) = 0;
};

}  // namespace plc_io
