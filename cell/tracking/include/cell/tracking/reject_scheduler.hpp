#pragma once
// When to fire the reject arm, in belt travel. The arm sits at arm_x_mm downstream of the optical
// axis; a part must be struck as its leading edge reaches the arm. The output takes latency_ms to
// act, so the command goes out early by latency x current belt speed. Pending pulses are kept in
// belt travel, not time, so a belt that slows or stops does not move the reject point.
// Pure: belt travel and speed come in as arguments.
#include <cstdint>
#include <optional>
#include <vector>

namespace cell::tracking {

struct RejectSchedulerParams {
  double arm_x_mm = 300.0;     // arm position along the belt, from the optical axis
  double latency_ms = 15.0;    // measured command-to-strike latency of the arm
  double pulse_ms = 20.0;      // output pulse length
};

struct PendingPulse {
  std::uint64_t part_id = 0;
  double strike_travel_mm = 0.0;  // belt travel at which the leading edge reaches the arm
};

class RejectScheduler {
 public:
  explicit RejectScheduler(RejectSchedulerParams params = {}) : params_(params) {}

  // Schedules the part whose leading edge has the belt-fixed coordinate lead_u_mm. Returns false
  // (and schedules nothing) if the strike point has already passed at `travel_now_mm`.
  bool schedule(std::uint64_t part_id, double lead_u_mm, double travel_now_mm);

  // The belt travel at which that leading edge reaches the arm, or nullopt if it has passed at
  // `travel_now_mm` (what schedule() decides, for a caller that keeps its own queue).
  std::optional<double> strike_travel_mm(double lead_u_mm, double travel_now_mm) const;

  // Belt travel at which the command for `p` must be issued at belt speed `speed_mm_s`.
  double command_travel_mm(const PendingPulse& p, double speed_mm_s) const;

  // The earliest pending pulse, if any.
  std::optional<PendingPulse> next() const;

  // Removes and returns every pulse whose command point is reached at `travel_mm`.
  std::vector<PendingPulse> take_due(double travel_mm, double speed_mm_s);

  std::size_t pending() const { return pending_.size(); }
  const RejectSchedulerParams& params() const { return params_; }
  void clear() { pending_.clear(); }

 private:
  RejectSchedulerParams params_;
  std::vector<PendingPulse> pending_;  // sorted by strike_travel_mm
};

}  // namespace cell::tracking
