#include "plc_io/clock.hpp"

#include <cerrno>
#include <ctime>

namespace plc_io {
namespace {
TimeNs monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<TimeNs>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}
}  // namespace

SteadyClock::SteadyClock() : origin_ns_(monotonic_ns()) {}

void SteadyClock::restart() { origin_ns_ = monotonic_ns(); }

TimeNs SteadyClock::now() const { return monotonic_ns() - origin_ns_; }

void SteadyClock::sleep_until(TimeNs deadline) {
  const TimeNs absolute = origin_ns_ + deadline;
  timespec ts{};
  ts.tv_sec = absolute / 1'000'000'000;
  ts.tv_nsec = absolute % 1'000'000'000;
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

void SteadyClock::sleep_until_spinning(TimeNs deadline, TimeNs spin_ns) {
  if (deadline - now() > spin_ns) sleep_until(deadline - spin_ns);
  while (now() < deadline) {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();  // tells the core (and a hypervisor) this is a spin
#endif
  }
}

TimeNs VirtualClock::now() const {
  std::lock_guard lock(mutex_);
  return now_ns_;
}

void VirtualClock::sleep_until(TimeNs deadline) {
  std::lock_guard lock(mutex_);
  if (deadline > now_ns_) now_ns_ = deadline;
}

}  // namespace plc_io
