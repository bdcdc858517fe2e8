#include "plc_io/modbus_frame.hpp"

#include <algorithm>

namespace plc_io::modbus {
namespace {

std::uint16_t be16(std::span<const std::uint8_t> b, std::size_t at) {
  return static_cast<std::uint16_t>((b[at] << 8) | b[at + 1]);
}

void put_be16(std::span<std::uint8_t> b, std::size_t at, std::uint16_t v) {
  b[at] = static_cast<std::uint8_t>(v >> 8);
  b[at + 1] = static_cast<std::uint8_t>(v & 0xFF);
}

bool is_served(std::uint8_t function) {
  switch (static_cast<Function>(function)) {
    case Function::read_holding_registers:
    case Function::read_input_registers:
    case Function::write_single_register:
    case Function::write_multiple_registers: return true;
  }
  return false;  // everything else, 0x17 (CVE-2022-0367) included, never reaches library code
}

bool is_write(Function f) {
  return f == Function::write_single_register || f == Function::write_multiple_registers;
}

bool in_any(const std::vector<AddressRange>& ranges, std::uint16_t address, std::uint16_t qty) {
  return std::any_of(ranges.begin(), ranges.end(),
                     [&](const AddressRange& r) { return r.contains(address, qty); });
}

const std::vector<AddressRange>& ranges_for(Function f, const RequestPolicy& p) {
  if (f == Function::read_input_registers) return p.input_readable;
  if (f == Function::read_holding_registers) return p.holding_readable;
  return p.holding_writable;
}

// Checks the PDU after the function code: sizes and quantities (exception 03, APP 6.x).
// Fills address, quantity and values. Returns the exception code, or 0 when valid.
std::uint8_t parse_pdu(std::span<const std::uint8_t> data, Request& r) {
  switch (r.function) {
    case Function::read_holding_registers:
    case Function::read_input_registers:
      if (data.size() != 4) return 0x03;
      r.address = be16(data, 0);
      r.quantity = be16(data, 2);
      return (r.quantity < 1 || r.quantity > max_read_registers) ? 0x03 : 0;
    case Function::write_single_register:
      if (data.size() != 4) return 0x03;
      r.address = be16(data, 0);
      r.quantity = 1;
      r.values[0] = be16(data, 2);
      return 0;
    case Function::write_multiple_registers: {
      if (data.size() < 5) return 0x03;
      r.address = be16(data, 0);
      r.quantity = be16(data, 2);
      const std::size_t byte_count = data[4];
      if (r.quantity < 1 || r.quantity > max_write_registers) return 0x03;
      if (byte_count != 2u * r.quantity || data.size() != 5 + byte_count) return 0x03;
      for (std::size_t i = 0; i < r.quantity; ++i) r.values[i] = be16(data, 5 + 2 * i);
      return 0;
    }
  }
  return 0x01;
}

FrameResult fail(FrameResult res, std::uint8_t function, Exception code, std::string_view why) {
  res.status = FrameStatus::exception;
  res.reply = exception_reply(res.request.transaction_id, res.request.unit_id, function, code);
  res.why = why;
  return res;
}

}  // namespace

FrameResult check_frame(std::span<const std::uint8_t> buffer, const RequestPolicy& policy) {
  FrameResult res;
  if (buffer.size() < 6) return res;
  const std::uint16_t length = be16(buffer, 4);
  if (length < min_mbap_length || length > max_framed_mbap_length) {
    res.status = FrameStatus::close;
    res.why = "MBAP length out of range";
    return res;
  }
  const std::size_t frame_bytes = 6 + std::size_t{length};
  if (buffer.size() < frame_bytes) return res;
  res.consumed = frame_bytes;
  if (be16(buffer, 2) != 0) {
    res.status = FrameStatus::discard;
    res.why = "MBAP protocol id is not 0 (not Modbus)";
    return res;
  }
  res.request.transaction_id = be16(buffer, 0);
  res.request.unit_id = buffer[6];
  const std::uint8_t function = buffer[7];
  const auto unit = res.request.unit_id;
  if (unit != policy.unit_id && unit != unit_id_any && unit != unit_id_zero)
    return fail(res, function, Exception::gateway_target_failed, "unit id is not ours");
  if (!is_served(function)) return fail(res, function, Exception::illegal_function, "function not served");
  if (length > max_mbap_length)  // complete, but over the spec's ADU limit (APP 4.1)
    return fail(res, function, Exception::illegal_data_value, "request longer than the spec allows");
  res.request.function = static_cast<Function>(function);
  if (is_write(res.request.function) && !policy.writes_allowed)
    return fail(res, function, Exception::illegal_function, "writes not allowed for this client");
  if (parse_pdu(buffer.subspan(8, frame_bytes - 8), res.request) != 0)
    return fail(res, function, Exception::illegal_data_value, "bad length, quantity or byte count");
  if (!in_any(ranges_for(res.request.function, policy), res.request.address, res.request.quantity))
    return fail(res, function, Exception::illegal_data_address, "address range not served");
  res.status = FrameStatus::request;
  return res;
}

std::array<std::uint8_t, 9> exception_reply(std::uint16_t transaction_id, std::uint8_t unit_id,
                                            std::uint8_t function, Exception code) {
  std::array<std::uint8_t, 9> r{};
  put_be16(r, 0, transaction_id);
  put_be16(r, 2, 0);
  put_be16(r, 4, 3);
  r[6] = unit_id;
  r[7] = static_cast<std::uint8_t>(function | 0x80);
  r[8] = static_cast<std::uint8_t>(code);
  return r;
}

namespace {
void put_header(std::span<std::uint8_t> out, const Request& request, std::size_t pdu_bytes) {
  put_be16(out, 0, request.transaction_id);
  put_be16(out, 2, 0);
  put_be16(out, 4, static_cast<std::uint16_t>(pdu_bytes + 1));
  out[6] = request.unit_id;
  out[7] = static_cast<std::uint8_t>(request.function);
}
}  // namespace

std::size_t read_reply(const Request& request, std::span<const std::uint16_t> values,
                       std::span<std::uint8_t, max_adu_bytes> out) {
  const std::size_t n = std::min<std::size_t>(values.size(), max_read_registers);
  put_header(out, request, 2 + 2 * n);
  out[8] = static_cast<std::uint8_t>(2 * n);
  for (std::size_t i = 0; i < n; ++i) put_be16(out, 9 + 2 * i, values[i]);
  return 9 + 2 * n;
}

std::size_t write_reply(const Request& request, std::span<std::uint8_t, max_adu_bytes> out) {
  put_header(out, request, 5);
  put_be16(out, 8, request.address);
  const bool single = request.function == Function::write_single_register;
  put_be16(out, 10, single ? request.values[0] : request.quantity);
  return 12;
}

}  // namespace plc_io::modbus
