#pragma once
// One client connection's bytes, without the socket: what recv() delivered goes in, every
// complete request in it is checked (modbus::check_frame) and answered in order, whatever the one
// before it was, and the replies come out. The server runs one per connection; the fuzzer drives
// it with arbitrary byte streams cut at arbitrary points, as TCP may deliver them.
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "plc_io/modbus_frame.hpp"

namespace plc_io {

// Executes one checked request into `reply` and returns its length (the server: the register map
// under its lock).
class RequestHandler {
 public:
  virtual ~RequestHandler() = default;
  virtual std::size_t execute(const modbus::Request& request,
                              std::span<std::uint8_t, modbus::max_adu_bytes> reply) = 0;
};

// What one call of received() did, for the server's statistics and log.
struct SessionEvents {
  std::uint64_t requests = 0, exceptions = 0, discarded = 0;
  bool framing_lost = false;  // the connection must be closed (after the answers queued)
};

class ModbusSession {
 public:
  // Two of the longest frames: a request behind one that is still being received always fits.
  static constexpr std::size_t rx_capacity = 2 * modbus::max_framed_bytes;

  explicit ModbusSession(const modbus::RequestPolicy& policy) : policy_(&policy) {}

  std::span<std::uint8_t> free_space() { return std::span(rx_).subspan(rx_size_); }
  // `n` bytes were written to free_space(): answers every complete request, appends the replies to
  // tx(). Returns false when framing is lost (the connection is to be closed once tx is sent).
  bool received(std::size_t n, RequestHandler& handler, SessionEvents& events);

  bool partial() const { return rx_size_ > 0; }  // a request has started and is not complete
  std::vector<std::uint8_t>& tx() { return tx_; }
  std::uint64_t answered() const { return answered_; }

 private:
  const modbus::RequestPolicy* policy_;
  std::array<std::uint8_t, rx_capacity> rx_{};
  std::size_t rx_size_ = 0;
  std::vector<std::uint8_t> tx_;
  std::uint64_t answered_ = 0;  // requests answered (valid or exception)
};

}  // namespace plc_io
