#include "cell/services/systemd_notify.hpp"

#include <systemd/sd-daemon.h>

#include <cstdlib>

namespace cell::services {

SystemdNotifier::SystemdNotifier() {
  const char* socket = std::getenv("NOTIFY_SOCKET");
  active_ = socket != nullptr && *socket != '\0';
  std::uint64_t usec = 0;
  if (active_ && sd_watchdog_enabled(0, &usec) > 0) watchdog_ = std::chrono::microseconds(usec);
}

void SystemdNotifier::ready(const std::string& status) {
  if (active_) sd_notifyf(0, "READY=1\nSTATUS=%s", status.c_str());
}

void SystemdNotifier::status(const std::string& status) {
  if (active_) sd_notifyf(0, "STATUS=%s", status.c_str());
}

void SystemdNotifier::stopping() {
  if (active_) sd_notify(0, "STOPPING=1");
}

void SystemdNotifier::ping() {
  if (watchdog_.count() == 0) return;
  const auto now = std::chrono::steady_clock::now();
  if (now < next_ping_) return;
  next_ping_ = now + watchdog_ / 2;
  sd_notify(0, "WATCHDOG=1");
}

}  // namespace cell::services
