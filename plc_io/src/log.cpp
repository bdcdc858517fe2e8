#include "plc_io/log.hpp"

#include <mutex>

#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

namespace plc_io {

std::shared_ptr<spdlog::sinks::dist_sink_mt> log_sinks() {
  static const auto sinks = [] {
    auto d = std::make_shared<spdlog::sinks::dist_sink_mt>();
    d->add_sink(std::make_shared<spdlog::sinks::stderr_sink_mt>());
    return d;
  }();
  return sinks;
}

std::shared_ptr<spdlog::logger> logger(const std::string& subsystem) {
  static std::mutex mutex;
  std::lock_guard lock(mutex);
  if (auto existing = spdlog::get(subsystem)) return existing;
  auto made = std::make_shared<spdlog::logger>(subsystem, log_sinks());
  spdlog::initialize_logger(made);  // registered, with the level set from the environment
  return made;
}

}  // namespace plc_io
