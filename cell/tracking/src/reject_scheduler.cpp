#include "cell/tracking/reject_scheduler.hpp"

#include <algorithm>

namespace cell::tracking {

std::optional<double> RejectScheduler::strike_travel_mm(double lead_u_mm, double travel_now_mm) const {
  const double strike = params_.arm_x_mm - lead_u_mm;
  if (strike < travel_now_mm) return std::nullopt;
  return strike;
}

bool RejectScheduler::schedule(std::uint64_t part_id, double lead_u_mm, double travel_now_mm) {
  const auto strike = strike_travel_mm(lead_u_mm, travel_now_mm);
  if (!strike) return false;
  const PendingPulse p{part_id, *strike};
  const auto at = std::upper_bound(
      pending_.begin(), pending_.end(), p,
      [](const PendingPulse& a, const PendingPulse& b) { return a.strike_travel_mm < b.strike_travel_mm; });
  pending_.insert(at, p);
  return true;
}

double RejectScheduler::command_travel_mm(const PendingPulse& p, double speed_mm_s) const {
  return p.strike_travel_mm - params_.latency_ms * 1e-3 * speed_mm_s;
}

std::optional<PendingPulse> RejectScheduler::next() const {
  if (pending_.empty()) return std::nullopt;
  return pending_.front();
}

std::vector<PendingPulse> RejectScheduler::take_due(double travel_mm, double speed_mm_s) {
  std::vector<PendingPulse> due;
  while (!pending_.empty() && command_travel_mm(pending_.front(), speed_mm_s) <= travel_mm) {
    due.push_back(pending_.front());
    pending_.erase(pending_.begin());
  }
  return due;
}

}  // namespace cell::tracking
