#pragma once
// Reject confirmation: every fired pulse expects one confirmation edge (a sensor on the arm or
// at the reject bin) within a window. A missing one raises a latched fault and is counted (food
// practice: confirm every reject). Pure: times come in.
#include <cstdint>
#include <deque>
#include <vector>

#include "plc_io/clock.hpp"
#include "plc_io/reject_defaults.hpp"

namespace plc_io {

struct ConfirmConfig {
  TimeNs window_ns = ns_from_ms(reject_defaults::confirm_window_ms);
};

struct ConfirmOutcome {
  std::uint32_t part_id = 0;
  bool confirmed = false;
  TimeNs fired = 0;
  TimeNs confirmed_at = 0;  // when confirmed
};

class RejectConfirmWatcher {
 public:
  explicit RejectConfirmWatcher(ConfirmConfig config) : config_(config) {}
  void expect(std::uint32_t part_id, TimeNs fired);
  // A confirmation edge: it confirms the oldest open pulse fired at or before `at` within the
  // window; an edge with none open is counted as unexpected.
  void on_confirm(TimeNs at);
  // Closes the pulses whose window has passed (missing: fault latches). Returns what was decided.
  std::vector<ConfirmOutcome> poll(TimeNs now);

  bool fault() const { return fault_; }
  void clear_fault() { fault_ = false; }
  std::uint64_t confirmed() const { return confirmed_; }
  std::uint64_t missing() const { return missing_; }
  std::uint64_t unexpected() const { return unexpected_; }

 private:
  ConfirmConfig config_;
  std::deque<ConfirmOutcome> open_;
  std::vector<ConfirmOutcome> decided_;
  bool fault_ = false;
  std::uint64_t confirmed_ = 0, missing_ = 0, unexpected_ = 0;
};

}  // namespace plc_io
