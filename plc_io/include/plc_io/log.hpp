#pragma once
// Named spdlog loggers, one per subsystem ("modbus", "belt", ...): device faults, recoveries,
// refusals and configuration changes go through them, never through fprintf. Every logger made
// here writes to one shared sink (stderr), to which a test can add a capturing sink.
#include <memory>
#include <string>

#include <spdlog/logger.h>
#include <spdlog/sinks/dist_sink.h>

namespace plc_io {

// The logger of `subsystem`, made on first use (thread-safe); never throws into the caller.
std::shared_ptr<spdlog::logger> logger(const std::string& subsystem);

// The sink every logger made by logger() writes to; tests add a ringbuffer sink to it.
std::shared_ptr<spdlog::sinks::dist_sink_mt> log_sinks();

}  // namespace plc_io
