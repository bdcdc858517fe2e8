#pragma once
// The camera layer's named spdlog logger ("camera"), created on first use; every fault a backend
// logs names its device.
#include <memory>

#include <spdlog/spdlog.h>

namespace cell::camera {

spdlog::logger& camera_log();

}  // namespace cell::camera
