#pragma once
// A serial port in raw mode (8N1, no flow control, no line discipline) through termios, with
// bounded reads and writes. The pan/tilt drivers (Pelco-D, Maestro) talk through it; a
// pseudo-terminal's slave end opens the same way, which is how their tests reach a peer.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

#include "plc_io/clock.hpp"
#include "plc_io/io_status.hpp"

namespace plc_io {

// The termios speed constant for a baud rate, or nullopt when termios has none.
std::optional<unsigned> termios_speed(int baud);

class SerialPort {
 public:
  SerialPort() = default;
  SerialPort(const SerialPort&) = delete;
  SerialPort& operator=(const SerialPort&) = delete;
  ~SerialPort() { close(); }

  IoStatus open(const std::string& device, int baud);
  void close();
  bool is_open() const { return fd_ >= 0; }

  // Writes every byte within `timeout` (IoCode::timeout otherwise).
  IoStatus write_all(const std::uint8_t* data, std::size_t n, TimeNs timeout);
  // Reads exactly n bytes within `timeout`; `got` says how many came (for the error message).
  IoStatus read_exact(std::uint8_t* out, std::size_t n, TimeNs timeout, std::size_t* got = nullptr);
  // Drops whatever has arrived unasked (a late reply to an earlier query).
  void drop_input();
  const std::string& device() const { return device_; }

 private:
  int fd_ = -1;
  std::string device_;
};

}  // namespace plc_io
