#pragma once
// Belt position sources that need no GPIO: a configured speed (settable, e.g. from the PLC's belt
// speed register), and a counter register on a remote Modbus device. Plus the pure pieces the
// encoders share: counter unwrapping and speed estimation.
#include <cstdint>
#include <mutex>

#include "plc_io/belt_position.hpp"
#include "plc_io/modbus_link.hpp"
#include "plc_io/register_words.hpp"

namespace plc_io {

// Travel = integral of a piecewise-constant speed. Thread-safe.
class ConfiguredSpeedBelt final : public BeltPosition {
 public:
  explicit ConfiguredSpeedBelt(double speed_mm_s);
  std::string name() const override { return "configured speed"; }
  IoStatus open() override { return IoStatus::success(); }
  void close() override {}
  IoStatus read(TimeNs now, BeltSample& out) override;
  void set_speed(TimeNs now, double speed_mm_s);  // from `now` on

 private:
  double travel_at(TimeNs now) const;
  mutable std::mutex mutex_;
  double speed_mm_s_;
  double travel_at_change_mm_ = 0.0;
  TimeNs changed_at_ = 0;
};

// Extends a wrapping hardware counter (16 or 32 bits) to 64 bits, assuming less than half a wrap
// between reads; negative steps are the belt running back.
class CounterUnwrapper {
 public:
  explicit CounterUnwrapper(unsigned bits) : bits_(bits) {}
  std::int64_t update(std::uint32_t raw);

 private:
  unsigned bits_;
  bool first_ = true;
  std::uint32_t last_raw_ = 0;
  std::int64_t total_ = 0;
};

// Speed from the travel over a window of at least `window_ns` (a smoothed finite difference).
class SpeedEstimator {
 public:
  explicit SpeedEstimator(TimeNs window_ns) : window_ns_(window_ns) {}
  double update(TimeNs now, double travel_mm);

 private:
  TimeNs window_ns_;
  TimeNs ref_time_ = -1;
  double ref_travel_ = 0.0;
  double speed_ = 0.0;
};

struct ModbusCounterConfig {
  ModbusLinkConfig link;
  std::uint16_t address = 0;
  bool input_registers = false;  // false: holding (function 03); true: input (04)
  unsigned bits = 32;            // 16: one register; 32: two, in `word_order`
  WordOrder word_order = WordOrder::high_first;
  double mm_per_count = 0.1;
  TimeNs speed_window_ns = ns_from_ms(50);
};

std::string validate(const ModbusCounterConfig& c);

class ModbusCounterEncoder final : public BeltPosition {
 public:
  ModbusCounterEncoder(ModbusCounterConfig config, const Clock& clock);
  std::string name() const override;
  IoStatus open() override;
  void close() override { link_.disconnect(); }
  IoStatus read(TimeNs now, BeltSample& out) override;
  std::int64_t counts() const { return counts_; }

 private:
  ModbusCounterConfig config_;
  ModbusLink link_;
  CounterUnwrapper unwrap_;
  SpeedEstimator speed_;
  std::int64_t counts_ = 0;
  std::int64_t origin_ = 0;
  bool have_origin_ = false;
};

}  // namespace plc_io
