#include "plc_io/reject_confirm.hpp"

#include <utility>

namespace plc_io {

void RejectConfirmWatcher::expect(std::uint32_t part_id, TimeNs fired) {
  open_.push_back({part_id, false, fired, 0});
}

void RejectConfirmWatcher::on_confirm(TimeNs at) {
  // Pulses whose window closed before this edge are missing, whatever comes now.
  while (!open_.empty() && open_.front().fired + config_.window_ns < at) {
    ++missing_;
    fault_ = true;
    decided_.push_back(open_.front());
    open_.pop_front();
  }
  if (open_.empty() || open_.front().fired > at) {
    ++unexpected_;
    return;
  }
  auto c = open_.front();
  open_.pop_front();
  c.confirmed = true;
  c.confirmed_at = at;
  ++confirmed_;
  decided_.push_back(c);
}

std::vector<ConfirmOutcome> RejectConfirmWatcher::poll(TimeNs now) {
  while (!open_.empty() && open_.front().fired + config_.window_ns < now) {
    ++missing_;
    fault_ = true;
    decided_.push_back(open_.front());
    open_.pop_front();
  }
  return std::exchange(decided_, {});
}

}  // namespace plc_io
