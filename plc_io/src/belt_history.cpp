#include "plc_io/belt_history.hpp"

#include <cmath>
#include <string>

namespace plc_io {
namespace {

std::string ms_text(TimeNs ns) { return std::to_string(ms_from_ns(ns)) + " ms"; }

bool finite(const BeltSample& s) { return std::isfinite(s.travel_mm) && std::isfinite(s.speed_mm_s); }

}  // namespace

BeltHistory::BeltHistory(BeltHistoryConfig config) : config_(config), ring_(std::max<std::size_t>(config.capacity, 2)) {}

BeltSample BeltHistory::sample(std::size_t i) const { return ring_[(head_ + i) % ring_.size()]; }

IoStatus BeltHistory::add(const BeltSample& s) {
  if (!finite(s)) return IoStatus::fail(IoCode::bad_value, "belt sample is not finite (travel or speed)");
  std::lock_guard lock(mutex_);
  if (size_ > 0 && s.time < sample(size_ - 1).time)
    return IoStatus::fail(IoCode::bad_value, "belt sample older than the newest one (time went back)");
  if (size_ == ring_.size()) {
    head_ = (head_ + 1) % ring_.size();
    --size_;
  }
  ring_[(head_ + size_) % ring_.size()] = s;
  ++size_;
  return IoStatus::success();
}

IoStatus BeltHistory::at(TimeNs t, BeltSample& out) const {
  std::lock_guard lock(mutex_);
  if (size_ == 0) return IoStatus::fail(IoCode::unavailable, "no belt sample yet");
  const BeltSample oldest = sample(0), newest = sample(size_ - 1);
  if (t < oldest.time)
    return IoStatus::fail(IoCode::unavailable, "belt history does not reach back to that instant (" +
                                                   ms_text(oldest.time - t) + " before its oldest sample)");
  if (t >= newest.time) {
    if (t - newest.time > config_.max_extrapolation_ns)
      return IoStatus::fail(IoCode::unavailable, "no belt sample for " + ms_text(t - newest.time) +
                                                     " (at most " + ms_text(config_.max_extrapolation_ns) +
                                                     " is bridged)");
    out = newest;
    out.travel_mm += newest.speed_mm_s * s_from_ns(t - newest.time);
    out.time = t;
    return IoStatus::success();
  }
  // The first sample after t, by bisection over the ring (samples are in time order).
  std::size_t lo = 0, hi = size_ - 1;
  while (hi - lo > 1) {
    const std::size_t mid = lo + (hi - lo) / 2;
    (sample(mid).time <= t ? lo : hi) = mid;
  }
  const BeltSample a = sample(lo), b = sample(hi);
  const double f = b.time == a.time ? 1.0 : static_cast<double>(t - a.time) / static_cast<double>(b.time - a.time);
  out.travel_mm = a.travel_mm + f * (b.travel_mm - a.travel_mm);
  out.speed_mm_s = a.speed_mm_s + f * (b.speed_mm_s - a.speed_mm_s);
  out.time = t;
  return IoStatus::success();
}

std::optional<BeltSample> BeltHistory::newest() const {
  std::lock_guard lock(mutex_);
  if (size_ == 0) return std::nullopt;
  return sample(size_ - 1);
}

void BeltHistory::clear() {
  std::lock_guard lock(mutex_);
  head_ = size_ = 0;
}

}  // namespace plc_io
