// libFuzzer harness: a byte stream goes through the request checker exactly as the server feeds
// it (frame after frame from one buffer), valid requests are executed against the register map,
// and the cell publishes in between. Invariants are checked with __builtin_trap so any build
// (libFuzzer or the replay driver) stops on them.
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "plc_io/modbus_frame.hpp"
#include "plc_io/plc_map.hpp"

namespace {

void require(bool ok) {
  if (!ok) __builtin_trap();
}

void check_reply(const plc_io::modbus::FrameResult& res, std::span<const std::uint8_t> buf) {
  using plc_io::modbus::FrameStatus;
  require(res.consumed <= buf.size());
  if (res.status == FrameStatus::exception) {
    require(res.reply[7] == (buf[7] | 0x80));
    require(res.reply[8] == 1 || res.reply[8] == 2 || res.reply[8] == 3 || res.reply[8] == 0x0B);
  }
  if (res.status != FrameStatus::incomplete && res.status != FrameStatus::close)
    require(res.consumed >= 8);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const std::uint8_t mode = data[0];
  plc_io::PlcMapConfig cfg;
  cfg.word_order = (mode & 1) ? plc_io::WordOrder::low_first : plc_io::WordOrder::high_first;
  cfg.plc_watchdog_ns = (mode & 2) ? plc_io::ns_from_ms(100) : 0;
  plc_io::PlcMap map(cfg);
  const auto policy = map.policy((mode & 4) == 0);
  std::span<const std::uint8_t> buf(data + 1, size - 1);
  std::array<std::uint8_t, plc_io::modbus::max_adu_bytes> reply{};
  plc_io::TimeNs now = 0;
  plc_io::CellSnapshot snap;
  for (int guard = 0; guard < 10000 && !buf.empty(); ++guard) {
    const auto res = plc_io::modbus::check_frame(buf, policy);
    check_reply(res, buf);
    if (res.status == plc_io::modbus::FrameStatus::request) {
      const std::size_t n = map.execute(res.request, now, reply);
      require(n >= 9 && n <= plc_io::modbus::max_adu_bytes);
      const auto f = res.request.function;
      const bool write = f == plc_io::modbus::Function::write_single_register ||
                         f == plc_io::modbus::Function::write_multiple_registers;
      if (reply[7] & 0x80) {  // the map refuses only writes that touch the belt speed (holding 3-4)
        const unsigned end = unsigned{res.request.address} + res.request.quantity;
        require(write && n == 9 && (reply[8] == 2 || reply[8] == 3));
        require(res.request.address <= plc_io::reg::plc_belt_speed_mm_s + 1 && end > plc_io::reg::plc_belt_speed_mm_s);
        require(reply[7] == (static_cast<std::uint8_t>(f) | 0x80));
      } else {
        require(reply[7] == static_cast<std::uint8_t>(f));
      }
      if (!write)
        require(n == 9u + 2u * res.request.quantity && reply[8] == 2 * res.request.quantity);
    }
    if (res.status == plc_io::modbus::FrameStatus::incomplete || res.status == plc_io::modbus::FrameStatus::close) break;
    buf = buf.subspan(res.consumed);
    // The cell side, driven by the same bytes: take commands, publish results now and then.
    now += plc_io::ns_from_ms(7);
    const auto cmd = map.take_commands(now);
    if (cmd.recipe_change) map.report_recipe_change(*cmd.recipe_change % 2 == 0);
    if (cmd.reset_counters) snap.counters = {};
    plc_io::InspectionResult r;
    r.sequence = ++snap.sequence;
    r.verdict = (res.request.transaction_id & 1) ? plc_io::Verdict::accept : plc_io::Verdict::reject;
    r.belt_at_capture_mm = static_cast<double>(res.request.transaction_id) * -1234.5;
    ++snap.counters.total;
    map.publish(snap, std::span(&r, (res.request.transaction_id & 2) ? 1 : 0), now);
  }
  const auto image = map.input_image();
  require(image[plc_io::reg::test_u16] == plc_io::reg::test_u16_value);
  require(image[plc_io::reg::results_pending] <= plc_io::result_fifo_depth);
  return 0;
}
