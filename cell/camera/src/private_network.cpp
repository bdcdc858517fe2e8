#include "cell/camera/private_network.hpp"

#include <net/if.h>
#include <sched.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <vector>

#include <fmt/format.h>

namespace cell::camera {

namespace {

std::string loopback_up() {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  if (fd < 0) return std::string("socket: ") + std::strerror(errno);
  ifreq request{};
  std::strncpy(request.ifr_name, "lo", IFNAMSIZ - 1);
  int rc = ::ioctl(fd, SIOCGIFFLAGS, &request);
  if (rc == 0) {
    request.ifr_flags = static_cast<short>(request.ifr_flags | IFF_UP | IFF_RUNNING);
    rc = ::ioctl(fd, SIOCSIFFLAGS, &request);
  }
  const int err = errno;
  ::close(fd);
  return rc == 0 ? std::string() : std::string("bringing lo up: ") + std::strerror(err);
}

int thread_count() {
  std::ifstream status("/proc/self/status");
  std::string key;
  while (status >> key) {
    if (key == "Threads:") {
      int n = 0;
      status >> n;
      return n;
    }
    status.ignore(4096, '\n');
  }
  return -1;
}

}  // namespace

std::string check_loopback_only() {
  std::vector<std::string> others;
  if (struct if_nameindex* list = ::if_nameindex()) {
    for (struct if_nameindex* i = list; i->if_index != 0; ++i)
      if (std::string(i->if_name) != "lo") others.emplace_back(i->if_name);
    ::if_freenameindex(list);
  }
  if (others.empty()) return {};
  std::string names;
  for (const std::string& n : others) names += (names.empty() ? "" : ", ") + n;
  return fmt::format("interfaces other than lo are visible: {}", names);
}

std::string enter_private_network() {
  static const std::string result = [] {
    if (const int n = thread_count(); n != 1)
      return fmt::format("the process already runs {} threads; a network namespace must be entered "
                         "before any thread starts", n);
    if (::unshare(CLONE_NEWNET) != 0)
      return fmt::format("unshare(CLONE_NEWNET) failed: {} (needs root or CAP_SYS_ADMIN)",
                         std::strerror(errno));
    if (std::string why = loopback_up(); !why.empty()) return why;
    return check_loopback_only();
  }();
  return result;
}

}  // namespace cell::camera
