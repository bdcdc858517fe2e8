#include "plc_io/belt_sources.hpp"

#include <array>

namespace plc_io {

ConfiguredSpeedBelt::ConfiguredSpeedBelt(double speed_mm_s) : speed_mm_s_(speed_mm_s) {}

double ConfiguredSpeedBelt::travel_at(TimeNs now) const {
  return travel_at_change_mm_ + speed_mm_s_ * s_from_ns(now - changed_at_);
}

IoStatus ConfiguredSpeedBelt::read(TimeNs now, BeltSample& out) {
  std::lock_guard lock(mutex_);
  out.travel_mm = travel_at(now);
  out.speed_mm_s = speed_mm_s_;
  out.time = now;
  return IoStatus::success();
}

void ConfiguredSpeedBelt::set_speed(TimeNs now, double speed_mm_s) {
  std::lock_guard lock(mutex_);
  travel_at_change_mm_ = travel_at(now);
  changed_at_ = now;
  speed_mm_s_ = speed_mm_s;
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
  if (!(c.mm_per_count > 0)) return "mm_per_count: expected a positive number";
  if (c.speed_window_ns <= 0) return "speed_window_ms: expected a positive number";
  return "";
}

ModbusCounterEncoder::ModbusCounterEncoder(ModbusCounterConfig config, const Clock& clock)
    : config_(std::move(config)), link_(config_.link, clock), unwrap_(config_.bits),
      speed_(config_.speed_window_ns) {}

std::string ModbusCounterEncoder::name() const {
  return "modbus counter " + std::to_string(config_.address) + " at " + link_.endpoint();
}

IoStatus ModbusCounterEncoder::open() {
  BeltSample s;
  return read(0, s);
}

IoStatus ModbusCounterEncoder::read(TimeNs now, BeltSample& out) {
  std::array<std::uint16_t, 2> regs{};
  const std::size_t n = config_.bits == 32 ? 2 : 1;
  const auto span = std::span(regs.data(), n);
  auto st = config_.input_registers ? link_.read_input(config_.address, span)
                                    : link_.read_holding(config_.address, span);
  if (!st.ok()) return st;
  const std::uint32_t raw = n == 2 ? get_u32(regs, config_.word_order) : regs[0];
  counts_ = unwrap_.update(raw);
  if (!have_origin_) {
    origin_ = counts_;  // travel since start
    have_origin_ = true;
  }
  out.travel_mm = static_cast<double>(counts_ - origin_) * config_.mm_per_count;
  out.speed_mm_s = speed_.update(now, out.travel_mm);
  out.time = now;
  return IoStatus::success();
}

}  // namespace plc_io
