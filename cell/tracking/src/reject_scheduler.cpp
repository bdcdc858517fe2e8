#include "cell/tracking/reject_scheduler.hpp"

namespace cell::tracking {

std::optional<double> RejectScheduler::strike_travel_mm(double lead_u_mm, double earliest_travel_mm) const {
  const double strike = params_.arm_x_mm - lead_u_mm;
  if (strike < earliest_travel_mm) return std::nullopt;
  return strike;
}

}  // namespace cell::tracking
