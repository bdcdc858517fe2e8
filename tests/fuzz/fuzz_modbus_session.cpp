// libFuzzer harness for the server's connection handling (ModbusSession, the code between recv()
// and send() for one connection): the input is a byte stream and the sizes of the pieces TCP
// delivers it in. Checked on every input:
//   - the replies equal those of a plain reference that frames the whole stream at once with
//     modbus::check_frame and executes on its own register map (so cutting the stream anywhere,
//     with a request behind an exception or a discarded frame, changes nothing);
//   - every reply is one well-formed Modbus TCP ADU, and there is one per request or exception;
//   - the session never holds more than its buffer, and closes exactly when framing is lost.
// __builtin_trap stops any build (libFuzzer or the replay driver) on a broken invariant.
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>
#include <vector>

#include "plc_io/modbus_frame.hpp"
#include "plc_io/modbus_session.hpp"
#include "plc_io/plc_map.hpp"

namespace {

void require(bool ok) {
  if (!ok) __builtin_trap();
}

struct MapHandler final : plc_io::RequestHandler {
  plc_io::PlcMap map;
  plc_io::TimeNs now = 0;
  explicit MapHandler(plc_io::PlcMapConfig c) : map(c) {}
  std::size_t execute(const plc_io::modbus::Request& r,
                      std::span<std::uint8_t, plc_io::modbus::max_adu_bytes> reply) override {
    now += plc_io::ns_from_ms(3);
    const std::size_t n = map.execute(r, now, reply);
    require(n >= 9 && n <= plc_io::modbus::max_adu_bytes);
    return n;
  }
};

struct Outcome {
  std::vector<std::uint8_t> tx;
  std::uint64_t answered = 0;
  bool closed = false;
};

// The reference: the whole stream in one buffer, frame after frame.
Outcome reference(std::span<const std::uint8_t> stream, const plc_io::modbus::RequestPolicy& policy,
                  MapHandler& h) {
  Outcome o;
  std::array<std::uint8_t, plc_io::modbus::max_adu_bytes> reply{};
  while (!stream.empty()) {
    const auto res = plc_io::modbus::check_frame(stream, policy);
    if (res.status == plc_io::modbus::FrameStatus::incomplete) break;
    if (res.status == plc_io::modbus::FrameStatus::close) {
      o.closed = true;
      break;
    }
    if (res.status == plc_io::modbus::FrameStatus::request) {
      const std::size_t n = h.execute(res.request, reply);
      o.tx.insert(o.tx.end(), reply.begin(), reply.begin() + static_cast<std::ptrdiff_t>(n));
      ++o.answered;
    } else if (res.status == plc_io::modbus::FrameStatus::exception) {
      o.tx.insert(o.tx.end(), res.reply.begin(), res.reply.end());
      ++o.answered;
    }
    stream = stream.subspan(res.consumed);
  }
  return o;
}

// The session, fed as recv() would feed it: pieces of the given sizes, never more than its room.
Outcome chunked(std::span<const std::uint8_t> stream, std::span<const std::uint8_t> cuts,
                const plc_io::modbus::RequestPolicy& policy, MapHandler& h) {
  Outcome o;
  plc_io::ModbusSession s(policy);
  std::size_t k = 0;
  while (!stream.empty() && !o.closed) {
    const std::size_t piece = cuts.empty() ? stream.size() : 1 + cuts[k++ % cuts.size()] * 3u;
    auto room = s.free_space();
    require(!room.empty());
    const std::size_t n = std::min({piece, room.size(), stream.size()});
    std::memcpy(room.data(), stream.data(), n);
    stream = stream.subspan(n);
    plc_io::SessionEvents ev;
    o.closed = !s.received(n, h, ev);
    require(o.closed == ev.framing_lost);
  }
  o.tx = s.tx();
  o.answered = s.answered();
  return o;
}

void check_adus(const std::vector<std::uint8_t>& tx, std::uint64_t answered) {
  std::size_t at = 0;
  std::uint64_t count = 0;
  while (at < tx.size()) {
    require(at + 9 <= tx.size());
    require(tx[at + 2] == 0 && tx[at + 3] == 0);  // protocol id 0
    const std::size_t len = static_cast<std::size_t>(tx[at + 4] << 8 | tx[at + 5]);
    require(len >= 3 && at + 6 + len <= tx.size());
    if (tx[at + 7] & 0x80) require(len == 3);
    at += 6 + len;
    ++count;
  }
  require(count == answered);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 2) return 0;
  const std::uint8_t mode = data[0];
  const std::size_t ncuts = std::min<std::size_t>(data[1] % 16, size - 2);
  const auto cuts = std::span(data + 2, ncuts);
  const auto stream = std::span(data + 2 + ncuts, size - 2 - ncuts);
  plc_io::PlcMapConfig cfg;
  cfg.word_order = (mode & 1) ? plc_io::WordOrder::low_first : plc_io::WordOrder::high_first;
  cfg.plc_watchdog_ns = (mode & 2) ? plc_io::ns_from_ms(10) : 0;
  MapHandler ref_map(cfg), ses_map(cfg);
  const auto policy = ref_map.map.policy((mode & 4) == 0);
  const Outcome ref = reference(stream, policy, ref_map);
  const Outcome ses = chunked(stream, cuts, policy, ses_map);
  require(ses.tx == ref.tx);
  require(ses.answered == ref.answered);
  require(ses.closed == ref.closed);
  check_adus(ses.tx, ses.answered);
  const auto a = ref_map.map.input_image(), b = ses_map.map.input_image();
  require(std::equal(a.begin(), a.end(), b.begin()));
  return 0;
}
