#pragma once
// Time for the cell: one monotonic nanosecond count since the run started.
// Pure layers take TimeNs as an argument; only the app and device twins hold a Clock.
#include <cstdint>
#include <mutex>

namespace plc_io {

using TimeNs = std::int64_t;

constexpr TimeNs ns_from_ms(double ms) { return static_cast<TimeNs>(ms * 1e6); }
constexpr TimeNs ns_from_s(double s) { return static_cast<TimeNs>(s * 1e9); }
constexpr double s_from_ns(TimeNs ns) { return static_cast<double>(ns) * 1e-9; }
constexpr double ms_from_ns(TimeNs ns) { return static_cast<double>(ns) * 1e-6; }

class Clock {
 public:
  virtual ~Clock() = default;
  virtual TimeNs now() const = 0;
  // Absolute-time sleep: returns at or after `deadline` (at once if it has passed).
  virtual void sleep_until(TimeNs deadline) = 0;
  // The same, for a deadline that must be met closely: a wall clock sleeps until `spin_ns` before it
  // and spins on the clock for the rest (a timer's wake-up is late by tens to hundreds of us).
  virtual void sleep_until_spinning(TimeNs deadline, TimeNs /*spin_ns*/) { sleep_until(deadline); }
};

// Wall time from CLOCK_MONOTONIC, with clock_nanosleep(TIMER_ABSTIME) so that sleeps do not drift.
class SteadyClock final : public Clock {
 public:
  SteadyClock();
  // The run starts now: now() counts from here (what was set up before, a camera opened, recipes
  // loaded, does not eat into the run's first seconds). Call it before any thread uses the clock.
  void restart();
  TimeNs now() const override;
  void sleep_until(TimeNs deadline) override;
  void sleep_until_spinning(TimeNs deadline, TimeNs spin_ns) override;

 private:
  TimeNs origin_ns_;
};

// Virtual time: moves only when told to, so a simulated run goes as fast as the CPU allows and is
// reproducible. sleep_until() jumps forward; time never goes back.
class VirtualClock final : public Clock {
 public:
  TimeNs now() const override;
  void sleep_until(TimeNs deadline) override;

 private:
  mutable std::mutex mutex_;
  TimeNs now_ns_ = 0;
};

}  // namespace plc_io
