#pragma once
// Belt travel in millimetres since start: from an encoder (GPIO quadrature, a Modbus counter
// register) or from a configured speed times time. Monotonic while the belt runs forward.
//
// Every source keeps a short timestamped history, so that the loop can place a frame at the
// travel of its exposure instant rather than of the instant it is processed (read_at).
#include "plc_io/clock.hpp"
#include "plc_io/device.hpp"

namespace plc_io {

struct BeltSample {
  double travel_mm = 0.0;   // belt travel since start at `time`
  double speed_mm_s = 0.0;  // current estimate
  TimeNs time = 0;
};

// Where a command sent at the sample acts: the belt `lead_ns` (the arm's latency) further on at its
// current speed. The one formula by which a reject fires early by latency times speed (the
// actuator fires when this reaches the strike point; the loop refuses a strike point short of it).
inline double reach_mm(const BeltSample& s, TimeNs lead_ns) { return s.travel_mm + s.speed_mm_s * s_from_ns(lead_ns); }

class BeltPosition : public Device {
 public:
  // The belt now (`now`: the clock's present): the latest sample, extrapolated by at most the
  // source's short horizon. Fails when the source has no fresh sample (link down, not open).
  virtual IoStatus read(TimeNs now, BeltSample& out) = 0;
  // The belt at a past instant `t` (e.g. a frame's exposure), interpolated between the samples
  // around it. IoCode::unavailable when `t` is outside the history the source keeps (older than
  // its oldest sample, or newer than its newest by more than it may extrapolate).
  virtual IoStatus read_at(TimeNs t, BeltSample& out) = 0;
};
// Every answer's travel is finite: a source whose travel is not finite answers
// IoCode::bad_value instead (a fault, never a number).

}  // namespace plc_io
