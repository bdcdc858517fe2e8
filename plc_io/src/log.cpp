#include "plc_io/log.hpp"

#include <cstdlib>
#include <mutex>

#include <spdlog/cfg/env.h>
#include <spdlog/sinks/stdout_color_sinks.h>

namespace plc_io {

std::shared_ptr<spdlog::logger> logger(const std::string& subsystem) {
  static std::mutex made;
  std::lock_guard lock(made);
  if (auto existing = spdlog::get(subsystem)) return existing;
  auto l = spdlog::stderr_color_mt(subsystem);
  // A logger made after the environment was read takes its level from it too.
  if (std::getenv("SPDLOG_LEVEL") != nullptr) spdlog::cfg::load_env_levels();
  return l;
}

}  // namespace plc_io
