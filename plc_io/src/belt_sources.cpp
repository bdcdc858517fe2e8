#include "plc_io/belt_sources.hpp"

#include <pthread.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>

#include "plc_io/log.hpp"

namespace plc_io {

ConfiguredSpeedBelt::ConfiguredSpeedBelt(double speed_mm_s, double max_speed_mm_s)
    : max_speed_mm_s_(max_speed_mm_s), segments_{Segment{0, 0.0, speed_mm_s}} {}

std::string ConfiguredSpeedBelt::check_speed(double speed_mm_s, double max_speed_mm_s) {
  if (!std::isfinite(speed_mm_s) || speed_mm_s < 0.0 || speed_mm_s > max_speed_mm_s)
    return "belt speed: expected a finite speed in [0, " + std::to_string(max_speed_mm_s) + "] mm/s, got " +
           std::to_string(speed_mm_s);
  return "";
}

IoStatus ConfiguredSpeedBelt::open() {
  std::lock_guard lock(mutex_);
  if (auto why = check_speed(segments_.front().speed_mm_s, max_speed_mm_s_); !why.empty())
    return IoStatus::fail(IoCode::config, why);
  return IoStatus::success();
}

IoStatus ConfiguredSpeedBelt::read_at(TimeNs t, BeltSample& out) {
  std::lock_guard lock(mutex_);
  if (trimmed_ && t < segments_.front().from)
    return IoStatus::fail(IoCode::unavailable, "configured speed: the speed before " +
                                                   std::to_string(ms_from_ns(segments_.front().from)) +
                                                   " ms is no longer kept");
  auto seg = std::upper_bound(segments_.begin(), segments_.end(), t,
                              [](TimeNs v, const Segment& s) { return v < s.from; });
  const Segment& s = seg == segments_.begin() ? segments_.front() : *std::prev(seg);
  out.travel_mm = s.travel_mm + s.speed_mm_s * s_from_ns(t - s.from);
  out.speed_mm_s = s.speed_mm_s;
  out.time = t;
  if (!std::isfinite(out.travel_mm)) return IoStatus::fail(IoCode::bad_value, "configured speed: travel is not finite");
  return IoStatus::success();
}

IoStatus ConfiguredSpeedBelt::set_speed(TimeNs now, double speed_mm_s) {
  if (auto why = check_speed(speed_mm_s, max_speed_mm_s_); !why.empty()) {
    logger("belt")->warn("configured speed: {}; the belt keeps its speed", why);
    return IoStatus::fail(IoCode::bad_value, why);
  }
  std::lock_guard lock(mutex_);
  const Segment& last = segments_.back();
  const TimeNs from = std::max(now, last.from);  // time never goes back
  segments_.push_back(Segment{from, last.travel_mm + last.speed_mm_s * s_from_ns(from - last.from), speed_mm_s});
  if (segments_.size() > kept_changes) {
    segments_.erase(segments_.begin());
    trimmed_ = true;
  }
  return IoStatus::success();
}

std::int64_t CounterUnwrapper::update(std::uint32_t raw) {
  const std::uint64_t modulus = std::uint64_t{1} << bits_;
  raw = static_cast<std::uint32_t>(raw & (modulus - 1));
  if (first_) {
    first_ = false;
    last_raw_ = raw;
    total_ = raw;
    return total_;
  }
  std::int64_t step = static_cast<std::int64_t>(raw) - static_cast<std::int64_t>(last_raw_);
  const auto half = static_cast<std::int64_t>(modulus / 2);
  if (step >= half) step -= static_cast<std::int64_t>(modulus);
  if (step < -half) step += static_cast<std::int64_t>(modulus);
  last_raw_ = raw;
  total_ += step;
  return total_;
}

double SpeedEstimator::update(TimeNs now, double travel_mm) {
  if (ref_time_ < 0) {
    ref_time_ = now;
    ref_travel_ = travel_mm;
    return speed_;
  }
  if (now - ref_time_ >= window_ns_) {
    speed_ = (travel_mm - ref_travel_) / s_from_ns(now - ref_time_);
    ref_time_ = now;
    ref_travel_ = travel_mm;
  }
  return speed_;
}

std::string validate(const ModbusCounterConfig& c) {
  if (auto e = validate(c.link); !e.empty()) return e;
  if (c.bits != 16 && c.bits != 32) return "bits: expected 16 or 32";
  if (!(c.mm_per_count > 0) || !std::isfinite(c.mm_per_count)) return "mm_per_count: expected a positive number";
  if (c.speed_window_ns <= 0) return "speed_window_ms: expected a positive number";
  if (c.poll_period_ns <= 0 || c.poll_period_ns > ns_from_s(1)) return "poll_period_ms: expected 0..1000 (not 0)";
  return "";
}

ModbusCounterEncoder::ModbusCounterEncoder(ModbusCounterConfig config, const Clock& clock)
    : config_(std::move(config)), clock_(clock), link_(config_.link, clock), unwrap_(config_.bits),
      speed_(config_.speed_window_ns), history_(config_.history) {}

ModbusCounterEncoder::~ModbusCounterEncoder() { close(); }

std::string ModbusCounterEncoder::name() const {
  return "modbus counter " + std::to_string(config_.address) + " at " + link_.endpoint();
}

IoStatus ModbusCounterEncoder::open() {
  if (poller_.joinable()) return IoStatus::success();
  if (auto e = validate(config_); !e.empty()) return IoStatus::fail(IoCode::config, e);
  if (auto st = poll_once(); !st.ok()) return st;
  {
    std::lock_guard lock(mutex_);
    stopping_ = false;
    open_ = true;
  }
  poller_ = std::thread([this] { run(); });
  return IoStatus::success();
}

void ModbusCounterEncoder::close() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
    open_ = false;
  }
  wake_.notify_all();
  if (poller_.joinable()) poller_.join();
  link_.disconnect();
}

// One read of the counter, stamped at the middle of the request (the device latched it then, give
// or take half the round trip).
IoStatus ModbusCounterEncoder::poll_once() {
  std::array<std::uint16_t, 2> regs{};
  const std::size_t n = config_.bits == 32 ? 2 : 1;
  const auto span = std::span(regs.data(), n);
  const TimeNs before = clock_.now();
  auto st = config_.input_registers ? link_.read_input(config_.address, span)
                                    : link_.read_holding(config_.address, span);
  const TimeNs stamp = before + (clock_.now() - before) / 2;
  if (!st.ok()) {
    std::lock_guard lock(mutex_);
    ++failed_polls_;
    last_error_ = st;
    return st;
  }
  const std::uint32_t raw = n == 2 ? get_u32(regs, config_.word_order) : regs[0];
  const std::int64_t counts = unwrap_.update(raw);
  if (!have_origin_) {
    origin_ = counts;  // travel since start
    have_origin_ = true;
  }
  BeltSample s;
  s.travel_mm = static_cast<double>(counts - origin_) * config_.mm_per_count;
  s.speed_mm_s = speed_.update(stamp, s.travel_mm);
  s.time = stamp;
  st = history_.add(s);
  std::lock_guard lock(mutex_);
  counts_ = counts;
  last_error_ = st;
  return st;
}

void ModbusCounterEncoder::run() {
  pthread_setname_np(pthread_self(), "belt-poller");
  const auto log = logger("belt");
  bool failing = false;
  std::unique_lock lock(mutex_);
  // Real time between polls, whatever the cell's clock: a virtual clock must not be moved by it.
  auto next = std::chrono::steady_clock::now();
  while (!stopping_) {
    lock.unlock();
    const IoStatus st = poll_once();
    if (!st.ok() && !failing) log->error("{}: {}", name(), st.message);
    if (st.ok() && failing) log->info("{}: reading again", name());
    failing = !st.ok();
    lock.lock();
    next += std::chrono::nanoseconds(config_.poll_period_ns);
    const auto now = std::chrono::steady_clock::now();
    if (next < now) next = now;  // a slow poll is not made up for with a burst
    wake_.wait_until(lock, next, [this] { return stopping_; });
  }
}

IoStatus ModbusCounterEncoder::with_link_status(IoStatus answer) const {
  if (answer.ok() || answer.code != IoCode::unavailable) return answer;
  std::lock_guard lock(mutex_);
  if (!open_) return IoStatus::fail(IoCode::not_open, name() + ": not open");
  if (!last_error_.ok()) answer.message = name() + ": " + answer.message + "; last poll: " + last_error_.message;
  else answer.message = name() + ": " + answer.message;
  return answer;
}

IoStatus ModbusCounterEncoder::read(TimeNs now, BeltSample& out) { return read_at(now, out); }

IoStatus ModbusCounterEncoder::read_at(TimeNs t, BeltSample& out) { return with_link_status(history_.at(t, out)); }

std::int64_t ModbusCounterEncoder::counts() const {
  std::lock_guard lock(mutex_);
  return counts_;
}

std::uint64_t ModbusCounterEncoder::failed_polls() const {
  std::lock_guard lock(mutex_);
  return failed_polls_;
}

}  // namespace plc_io
