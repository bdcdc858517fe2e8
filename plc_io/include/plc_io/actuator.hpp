#pragma once
// The actuation thread: a queue of scheduled reject pulses, fired through a RejectOutput at their
// time (absolute-time sleep through the Clock) or at a belt travel (re-estimated from the belt's
// position and speed, so stops and speed changes do not move the reject point; early by the
// arm's latency times the belt's speed at that moment). Each firing's lateness is measured. Two
// ways to run, one implementation: start() a real-time thread, or step it under virtual time with
// fire_due(until). The cell's loop uses it for every reject, simulated or real.
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include "plc_io/belt_position.hpp"
#include "plc_io/clock.hpp"
#include "plc_io/reject_defaults.hpp"
#include "plc_io/reject_output.hpp"

namespace plc_io {

struct ActuatorConfig {
  TimeNs pulse_ns = ns_from_ms(reject_defaults::pulse_ms);
  TimeNs fine_sleep_ns = ns_from_ms(2);   // the last stretch is one absolute sleep
  // ...whose last 0.2 ms is spun on the clock: a sleeping thread wakes up to 0.3 ms late on a
  // virtual machine even at SCHED_FIFO (0.6 mm of belt at 2000 mm/s); a spin costs 0.2 ms of CPU a pulse.
  TimeNs spin_ns = 200'000;
  TimeNs belt_poll_ns = ns_from_ms(1);    // travel entries: how often the belt is re-read
  bool try_realtime_priority = true;      // SCHED_FIFO if allowed; the thread works without it
};

struct FiredPulse {
  std::uint32_t part_id = 0;
  TimeNs scheduled = 0;  // for travel entries: when the belt reached the travel (interpolated)
  TimeNs fired = 0;      // the clock at the pulse() call
  TimeNs lateness() const { return fired - scheduled; }
  IoStatus status;
};

class Actuator {
 public:
  // `belt` may be null when only time entries are used.
  Actuator(RejectOutput& output, Clock& clock, ActuatorConfig config, BeltPosition* belt = nullptr);
  Actuator(const Actuator&) = delete;
  Actuator& operator=(const Actuator&) = delete;
  ~Actuator();

  void schedule_at_time(TimeNs at, std::uint32_t part_id);
  // Fires when the belt is `lead_ns` (the arm's latency) short of `travel_mm` at its current
  // speed, i.e. when travel + speed x lead reaches travel_mm: a stopped belt holds the pulse.
  void schedule_at_travel(double travel_mm, std::uint32_t part_id, TimeNs lead_ns = 0);
  void set_inhibit(bool inhibit);  // while set, due pulses are dropped (counted), not fired

  void start();
  void stop();
  // Virtual time: fires, in order, every entry due at or before `until` (the clock is moved to
  // each entry's time first). With a belt, it is read every belt_poll_ns up to `until`, as the
  // thread does; a travel entry's time is interpolated between the two reads around its point.
  // Returns how many fired.
  std::size_t fire_due(TimeNs until);

  std::vector<FiredPulse> take_fired();
  std::size_t pending() const;
  std::uint64_t inhibited() const;
  bool realtime() const { return realtime_; }  // SCHED_FIFO was granted to the thread

 private:
  struct Entry {
    TimeNs at = 0;              // time entries
    std::optional<double> travel_mm;  // travel entries
    std::uint32_t part_id = 0;
    TimeNs lead_ns = 0;         // travel entries: fire this long before the belt gets there
  };
  void run();
  std::size_t fire_due_step(TimeNs until);
  void fire(const Entry& e, TimeNs scheduled);
  std::optional<TimeNs> next_time_due(TimeNs now, const BeltSample* belt, std::size_t& index);

  RejectOutput& output_;
  Clock& clock_;
  ActuatorConfig config_;
  BeltPosition* belt_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::vector<Entry> queue_;
  std::vector<FiredPulse> fired_;
  bool inhibit_ = false;
  std::uint64_t inhibited_ = 0;
  bool running_ = false;
  std::thread thread_;
  BeltSample last_sample_{};
  bool have_sample_ = false;
  bool realtime_ = false;
};

}  // namespace plc_io
