#pragma once
// One named spdlog logger per subsystem ("line", "camera", "plc", ...), made on first use; all
// write to stderr with the subsystem's name, and the level comes from SPDLOG_LEVEL (e.g. "debug",
// "line=debug"). spdlog never throws into the caller.
#include <memory>
#include <string>

#include <spdlog/spdlog.h>

namespace plc_io {

std::shared_ptr<spdlog::logger> logger(const std::string& subsystem);

}  // namespace plc_io
