#pragma once
// Where to strike, in belt travel. The arm sits at arm_x_mm downstream of the optical axis; a part
// must be struck as its leading edge reaches the arm. Strikes are held in belt travel, not time, so
// a belt that slows or stops does not move the reject point; the actuator (plc_io::Actuator) fires
// each one early by the arm's latency times the belt's speed (plc_io::reach_mm). Pure: belt travel
// comes in as an argument.
#include <optional>

#include "plc_io/reject_defaults.hpp"

namespace cell::tracking {

struct RejectSchedulerParams {
  double arm_x_mm = plc_io::reject_defaults::arm_x_mm;      // arm position along the belt, from the optical axis
  double latency_ms = plc_io::reject_defaults::latency_ms;  // measured command-to-strike latency of the arm
  double pulse_ms = plc_io::reject_defaults::pulse_ms;      // output pulse length
};

class RejectScheduler {
 public:
  explicit RejectScheduler(RejectSchedulerParams params = {}) : params_(params) {}

  // The belt travel at which the leading edge with belt-fixed coordinate lead_u_mm reaches the
  // arm, or nullopt if that is short of `earliest_travel_mm` (the earliest travel a pulse sent now
  // can strike at): the strike point has passed.
  std::optional<double> strike_travel_mm(double lead_u_mm, double earliest_travel_mm) const;

  const RejectSchedulerParams& params() const { return params_; }

 private:
  RejectSchedulerParams params_;
};

}  // namespace cell::tracking
