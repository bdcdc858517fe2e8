#pragma once
// Runs the calling thread at SCHED_FIFO `priority` while it lives (0: leaves it alone), then gives
// it back its former policy. Real time only: a line PC gives the frame loop and the camera's thread
// a real-time priority below the actuation's (plc_io::Actuator, 80), so that a busy process at
// normal priority cannot hold a frame back. The caller has checked the range (1..99).
#include <pthread.h>
#include <sched.h>

#include <cstring>
#include <stdexcept>
#include <string>

namespace cell::line {

class RealtimeThread {
 public:
  explicit RealtimeThread(int priority) {
    if (priority <= 0) return;
    if (pthread_getschedparam(pthread_self(), &policy_, &before_) != 0)
      throw std::runtime_error("loop.realtime_priority: cannot read the thread's scheduling policy");
    sched_param sp{};
    sp.sched_priority = priority;
    if (const int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp); e != 0)
      throw std::runtime_error("loop.realtime_priority " + std::to_string(priority) + ": SCHED_FIFO refused (" +
                               std::strerror(e) + "; it needs CAP_SYS_NICE or an rtprio limit)");
    set_ = true;
  }
  ~RealtimeThread() {
    if (set_) pthread_setschedparam(pthread_self(), policy_, &before_);
  }
  RealtimeThread(const RealtimeThread&) = delete;
  RealtimeThread& operator=(const RealtimeThread&) = delete;

 private:
  int policy_ = SCHED_OTHER;
  sched_param before_{};
  bool set_ = false;
};

}  // namespace cell::line
