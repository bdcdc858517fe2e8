#include "cell/camera/frame_watchdog.hpp"

#include <fmt/format.h>

namespace cell::camera {

std::string silence_message(const std::string& camera_name, plc_io::TimeNs silent_ns) {
  return fmt::format("camera '{}' silent for {:.0f} ms", camera_name, plc_io::ms_from_ns(silent_ns));
}

}  // namespace cell::camera
