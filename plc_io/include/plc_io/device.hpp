#pragma once
// Common lifecycle of every field device (STYLE 4): constructed = configured (parsed, no I/O),
// open() = talking, outputs safe; close() = released, outputs at their safe level.
// Devices are owned once and never copied or moved.
#include <string>

#include "plc_io/io_status.hpp"

namespace plc_io {

class Device {
 public:
  Device() = default;
  Device(const Device&) = delete;
  Device& operator=(const Device&) = delete;
  virtual ~Device() = default;

  virtual std::string name() const = 0;
  virtual IoStatus open() = 0;
  virtual void close() = 0;
};

}  // namespace plc_io
