#pragma once
// A short history of timestamped belt samples, answering for any instant inside it (linear
// interpolation between the two samples around it) or a little past its newest sample (at that
// sample's speed), and saying plainly when it cannot. Pure apart from its mutex: one writer (a
// poller or edge thread) and any readers.
#include <cstddef>
#include <mutex>
#include <optional>
#include <vector>

#include "plc_io/belt_position.hpp"
#include "plc_io/io_status.hpp"

namespace plc_io {

struct BeltHistoryConfig {
  std::size_t capacity = 512;                    // samples kept (about 1 s at a 2 ms poll)
  // How far past the newest sample it answers, at that sample's speed: a few missed polls (a
  // loaded machine), not a dead link.
  TimeNs max_extrapolation_ns = ns_from_ms(25);
};

class BeltHistory {
 public:
  explicit BeltHistory(BeltHistoryConfig config = {});

  // Appends a sample. A sample older than the newest is refused (time never goes back), as is
  // one whose travel or speed is not finite: both return IoCode::bad_value and change nothing.
  IoStatus add(const BeltSample& s);
  IoStatus at(TimeNs t, BeltSample& out) const;
  std::optional<BeltSample> newest() const;
  void clear();

 private:
  BeltSample sample(std::size_t i) const;  // i-th oldest, under the lock
  BeltHistoryConfig config_;
  mutable std::mutex mutex_;
  std::vector<BeltSample> ring_;
  std::size_t head_ = 0, size_ = 0;  // oldest at head_
};

}  // namespace plc_io
