#include "camera_log.hpp"

#include <spdlog/sinks/stdout_color_sinks.h>

namespace cell::camera {

spdlog::logger& camera_log() {
  // The composition root may have registered its own "camera" logger (sinks, level): use it.
  static const std::shared_ptr<spdlog::logger> logger = [] {
    if (auto existing = spdlog::get("camera")) return existing;
    return spdlog::stderr_color_mt("camera");
  }();
  return *logger;
}

}  // namespace cell::camera
