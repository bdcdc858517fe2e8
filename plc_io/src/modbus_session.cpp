#include "plc_io/modbus_session.hpp"

#include <algorithm>
#include <cstring>

namespace plc_io {

bool ModbusSession::received(std::size_t n, RequestHandler& handler, SessionEvents& events) {
  rx_size_ += std::min(n, rx_.size() - rx_size_);
  std::array<std::uint8_t, modbus::max_adu_bytes> reply{};
  std::size_t offset = 0;
  bool keep = true;
  while (keep && offset < rx_size_) {
    const auto res = modbus::check_frame(std::span(rx_.data() + offset, rx_size_ - offset), *policy_);
    if (res.status == modbus::FrameStatus::incomplete) break;
    offset += res.consumed;
    switch (res.status) {
      case modbus::FrameStatus::request: {
        const std::size_t len = handler.execute(res.request, reply);
        tx_.insert(tx_.end(), reply.begin(), reply.begin() + static_cast<std::ptrdiff_t>(len));
        ++answered_;
        ++events.requests;
        break;
      }
      case modbus::FrameStatus::exception:
        tx_.insert(tx_.end(), res.reply.begin(), res.reply.end());
        ++answered_;
        ++events.exceptions;
        break;
      case modbus::FrameStatus::discard: ++events.discarded; break;
      case modbus::FrameStatus::close:
        events.framing_lost = true;
        keep = false;
        break;
      case modbus::FrameStatus::incomplete: break;
    }
  }
  // What is left is the start of the next request (never more than one frame: it fits).
  std::memmove(rx_.data(), rx_.data() + offset, rx_size_ - offset);
  rx_size_ -= offset;
  return keep;
}

}  // namespace plc_io
