#pragma once
// systemd's notify protocol (libsystemd's sd_notify): READY=1 once the cell serves, STATUS= lines,
// WATCHDOG=1 from the frame loop itself, so a loop that hangs stops the pings and systemd restarts
// the service (WatchdogSec= in packaging/cell.service). Outside systemd (no NOTIFY_SOCKET) every
// call does nothing.
#include <chrono>
#include <cstdint>
#include <string>

namespace cell::services {

class SystemdNotifier {
 public:
  SystemdNotifier();  // reads NOTIFY_SOCKET and WATCHDOG_USEC once
  bool active() const { return active_; }
  std::chrono::microseconds watchdog_interval() const { return watchdog_; }  // 0: no watchdog

  void ready(const std::string& status);
  void status(const std::string& status);
  void stopping();
  // From the frame loop, as often as it likes: a ping goes out when half the interval has passed.
  void ping();

 private:
  bool active_ = false;
  std::chrono::microseconds watchdog_{0};
  std::chrono::steady_clock::time_point next_ping_{};
};

}  // namespace cell::services
