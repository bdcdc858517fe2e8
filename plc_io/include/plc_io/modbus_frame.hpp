#pragma once
// A pure Modbus TCP request checker: bytes in, either a valid request or the exact reply (an
// exception, a silent discard, or "close the connection"). No I/O, no clock, no library code:
// only requests that pass here reach the register map. This is what the fuzzer drives.
//
// Spec references: "MODBUS Application Protocol Specification V1.1b3" (APP) and
// "MODBUS Messaging on TCP/IP Implementation Guide V1.0b" (TCP).
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

namespace plc_io::modbus {

constexpr std::size_t mbap_bytes = 7;            // TCP 3.1.3: transaction, protocol, length, unit
constexpr std::size_t max_pdu_bytes = 253;       // APP 4.1: 256-byte serial ADU minus address + CRC
constexpr std::size_t max_adu_bytes = mbap_bytes + max_pdu_bytes - 1;  // 260 (unit id is in both)
constexpr std::uint16_t min_mbap_length = 2;     // unit id + function code
constexpr std::uint16_t max_mbap_length = 1 + max_pdu_bytes;  // 254
// The longest frame a request can still delimit itself: function 16 with the largest byte count a
// byte holds (unit + function + address + quantity + count + 255 data bytes). Such a frame is over
// the spec's ADU limit but complete, so it is answered (exception 03) and the next request read;
// only a longer MBAP length means framing is lost.
constexpr std::uint16_t max_framed_mbap_length = 1 + 1 + 4 + 1 + 255;  // 262
constexpr std::size_t max_framed_bytes = 6 + std::size_t{max_framed_mbap_length};
constexpr std::uint16_t max_read_registers = 125;   // APP 6.3 / 6.4: 1..0x7D
constexpr std::uint16_t max_write_registers = 123;  // APP 6.12: 1..0x7B
constexpr std::uint8_t unit_id_any = 0xFF;          // TCP 4.4.1.3: "not used" on a direct link
constexpr std::uint8_t unit_id_zero = 0x00;

enum class Function : std::uint8_t {
  read_holding_registers = 0x03,
  read_input_registers = 0x04,
  write_single_register = 0x06,
  write_multiple_registers = 0x10,
};

enum class Exception : std::uint8_t {
  illegal_function = 0x01,
  illegal_data_address = 0x02,
  illegal_data_value = 0x03,
  server_device_failure = 0x04,
  gateway_target_failed = 0x0B,  // a unit id that is not ours: nobody behind us answers it
};

struct AddressRange {
  std::uint16_t first = 0;
  std::uint16_t count = 0;
  bool contains(std::uint16_t address, std::uint16_t quantity) const {
    return address >= first && std::uint32_t{address} + quantity <= std::uint32_t{first} + count;
  }
};

// What the server serves: addresses per function, its unit id, whether this client may write.
struct RequestPolicy {
  std::uint8_t unit_id = 1;  // 0 and 255 are accepted as well (TCP 4.4.1.3)
  std::vector<AddressRange> input_readable;    // function 04
  std::vector<AddressRange> holding_readable;  // function 03
  std::vector<AddressRange> holding_writable;  // functions 06 and 16
  bool writes_allowed = true;                  // false: read-only mode or not on the allow-list
};

struct Request {
  std::uint16_t transaction_id = 0;
  std::uint8_t unit_id = 0;
  Function function = Function::read_holding_registers;
  std::uint16_t address = 0;
  std::uint16_t quantity = 0;
  std::array<std::uint16_t, max_write_registers> values{};  // writes: `quantity` values
};

enum class FrameStatus {
  incomplete,  // wait for more bytes (the caller owns the deadline)
  request,     // `request` is valid; `consumed` bytes form it
  exception,   // send `reply` (9 bytes); `consumed` bytes are dropped
  discard,     // not Modbus (protocol id != 0): drop `consumed` bytes silently (TCP 3.1.3)
  close,       // framing is lost (MBAP length under 2 or over 262): close the connection
};

struct FrameResult {
  FrameStatus status = FrameStatus::incomplete;
  std::size_t consumed = 0;
  Request request;
  std::array<std::uint8_t, 9> reply{};
  std::string_view why;  // one phrase for the log
};

FrameResult check_frame(std::span<const std::uint8_t> buffer, const RequestPolicy& policy);

// Reply builders. Each returns the number of bytes written to `out` (at most max_adu_bytes).
std::array<std::uint8_t, 9> exception_reply(std::uint16_t transaction_id, std::uint8_t unit_id,
                                            std::uint8_t function, Exception code);
std::size_t read_reply(const Request& request, std::span<const std::uint16_t> values,
                       std::span<std::uint8_t, max_adu_bytes> out);
std::size_t write_reply(const Request& request, std::span<std::uint8_t, max_adu_bytes> out);

}  // namespace plc_io::modbus
