#pragma once
// Belt position sources that need no GPIO: a configured speed (settable, e.g. from the PLC's belt
// speed register), and a counter register on a remote Modbus device. Plus the pure pieces the
// encoders share: counter unwrapping and speed estimation.
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "plc_io/belt_history.hpp"
#include "plc_io/belt_position.hpp"
#include "plc_io/modbus_link.hpp"
#include "plc_io/register_words.hpp"

namespace plc_io {

// Travel = integral of a piecewise-constant speed. Thread-safe. Its history is the list of the
// last speed changes: it answers for any instant since the oldest change it keeps.
class ConfiguredSpeedBelt final : public BeltPosition {
 public:
  static constexpr std::size_t kept_changes = 64;

  explicit ConfiguredSpeedBelt(double speed_mm_s, double max_speed_mm_s = 10000.0);
  std::string name() const override { return "configured speed"; }
  IoStatus open() override;  // refuses a configured speed set_speed() would refuse
  void close() override {}
  IoStatus read(TimeNs now, BeltSample& out) override { return read_at(now, out); }
  IoStatus read_at(TimeNs t, BeltSample& out) override;
  // From `now` on. Only a finite speed in [0, max] is taken (a NaN or negative speed would poison
  // the travel for good); anything else is refused with IoCode::bad_value and the old speed kept.
  IoStatus set_speed(TimeNs now, double speed_mm_s);
  static std::string check_speed(double speed_mm_s, double max_speed_mm_s);  // "" or why not

 private:
  struct Segment {
    TimeNs from = 0;
    double travel_mm = 0.0;  // at `from`
    double speed_mm_s = 0.0;
  };
  mutable std::mutex mutex_;
  double max_speed_mm_s_;
  std::vector<Segment> segments_;  // in time order; the first one reaches back forever until trimmed
  bool trimmed_ = false;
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
  TimeNs poll_period_ns = ns_from_ms(2);  // the poller thread reads the counter this often
  BeltHistoryConfig history;              // samples kept, and how far past the newest one is bridged
};

std::string validate(const ModbusCounterConfig& c);

// One poller thread owns the libmodbus link: it reads the counter every poll period and publishes
// timestamped samples (stamped at the middle of each request) to a history. Readers, from any
// thread, only read the history: they never touch the link, so a slow or failing device never
// holds up the actuation or the frame loop, and no two threads share a libmodbus context.
class ModbusCounterEncoder final : public BeltPosition {
 public:
  ModbusCounterEncoder(ModbusCounterConfig config, const Clock& clock);
  ~ModbusCounterEncoder() override;
  std::string name() const override;
  IoStatus open() override;   // one read (a dead device is refused at start), then the poller runs
  void close() override;      // stops the poller, then the link
  IoStatus read(TimeNs now, BeltSample& out) override;
  IoStatus read_at(TimeNs t, BeltSample& out) override;
  std::int64_t counts() const;
  std::uint64_t failed_polls() const;

 private:
  IoStatus poll_once();  // the poller thread's, and open()'s before the thread starts
  void run();
  IoStatus with_link_status(IoStatus answer) const;

  ModbusCounterConfig config_;
  const Clock& clock_;
  ModbusLink link_;
  CounterUnwrapper unwrap_;
  SpeedEstimator speed_;
  BeltHistory history_;
  std::int64_t origin_ = 0;
  bool have_origin_ = false;
  mutable std::mutex mutex_;  // guards what readers see of the poller's state
  std::int64_t counts_ = 0;
  std::uint64_t failed_polls_ = 0;
  IoStatus last_error_;
  bool stopping_ = false, open_ = false;
  std::condition_variable wake_;
  std::thread poller_;
};

}  // namespace plc_io
