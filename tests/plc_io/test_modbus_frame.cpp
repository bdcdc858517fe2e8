#include <doctest/doctest.h>

#include <vector>

#include "conformance_cases.hpp"
#include "plc_io/modbus_frame.hpp"
#include "plc_io/plc_map.hpp"

using namespace test_modbus;
using plc_io::modbus::FrameStatus;

namespace {
plc_io::modbus::RequestPolicy cell_policy(bool writes = true) {
  return plc_io::PlcMap(plc_io::PlcMapConfig{}).policy(writes);
}
}  // namespace

TEST_CASE("every conformance case gets its exact answer from the checker") {
  const auto policy = cell_policy();
  const auto cases = conformance_cases();
  CHECK(cases.size() >= 40);
  for (const auto& k : cases) {
    CAPTURE(k.name);
    const auto res = plc_io::modbus::check_frame(k.frame, policy);
    switch (k.answer) {
      case Answer::reply:
        REQUIRE(res.status == FrameStatus::exception);
        CHECK(res.consumed == k.frame.size());
        CHECK(std::vector<std::uint8_t>(res.reply.begin(), res.reply.end()) == k.reply);
        break;
      case Answer::silent:
        REQUIRE(res.status == FrameStatus::discard);
        CHECK(res.consumed == k.frame.size());
        break;
      case Answer::close: CHECK(res.status == FrameStatus::close); break;
    }
  }
}

TEST_CASE("a valid read is parsed with its transaction id, unit, address and quantity") {
  const auto f = req(0xBEEF, 1, {4, 0, 12, 0, 44});
  const auto res = plc_io::modbus::check_frame(f, cell_policy());
  REQUIRE(res.status == FrameStatus::request);
  CHECK(res.consumed == f.size());
  CHECK(res.request.transaction_id == 0xBEEF);
  CHECK(res.request.address == 12);
  CHECK(res.request.quantity == 44);
}

TEST_CASE("unit ids 0 and 255 are answered like our own") {
  for (std::uint8_t unit : {std::uint8_t{0}, std::uint8_t{255}, std::uint8_t{1}}) {
    const auto res = plc_io::modbus::check_frame(req(1, unit, {3, 0, 100, 0, 56}), cell_policy());
    CHECK(res.status == FrameStatus::request);
  }
}

TEST_CASE("write multiple decodes its values in order") {
  const auto f = req(9, 1, {16, 0, 1, 0, 2, 4, 0x00, 0x07, 0xAB, 0xCD});
  const auto res = plc_io::modbus::check_frame(f, cell_policy());
  REQUIRE(res.status == FrameStatus::request);
  CHECK(res.request.quantity == 2);
  CHECK(res.request.values[0] == 7);
  CHECK(res.request.values[1] == 0xABCD);
}

TEST_CASE("every proper prefix of a valid frame is incomplete, never an answer") {
  const auto f = req(3, 1, {16, 0, 0, 0, 3, 6, 0, 1, 0, 2, 0, 3});
  for (std::size_t n = 0; n < f.size(); ++n) {
    CAPTURE(n);
    CHECK(plc_io::modbus::check_frame(std::span(f.data(), n), cell_policy()).status == FrameStatus::incomplete);
  }
}

TEST_CASE("two frames back to back: the first is consumed alone") {
  auto f = req(1, 1, {4, 0, 0, 0, 1});
  const auto second = req(2, 1, {3, 0, 0, 0, 1});
  const std::size_t first_size = f.size();
  f.insert(f.end(), second.begin(), second.end());
  const auto res = plc_io::modbus::check_frame(f, cell_policy());
  CHECK(res.status == FrameStatus::request);
  CHECK(res.consumed == first_size);
}

TEST_CASE("writes are refused with illegal function when the client may not write") {
  const auto policy = cell_policy(false);
  auto res = plc_io::modbus::check_frame(req(5, 1, {6, 0, 0, 0, 1}), policy);
  REQUIRE(res.status == FrameStatus::exception);
  CHECK(std::vector<std::uint8_t>(res.reply.begin(), res.reply.end()) == exc(5, 1, 6, 1));
  res = plc_io::modbus::check_frame(req(6, 1, {16, 0, 0, 0, 1, 2, 0, 1}), policy);
  CHECK(std::vector<std::uint8_t>(res.reply.begin(), res.reply.end()) == exc(6, 1, 16, 1));
  CHECK(plc_io::modbus::check_frame(req(7, 1, {3, 0, 0, 0, 5}), policy).status == FrameStatus::request);
}

TEST_CASE("read and write replies have the spec's layout") {
  const auto res = plc_io::modbus::check_frame(req(0x0102, 1, {4, 0, 0, 0, 2}), cell_policy());
  REQUIRE(res.status == FrameStatus::request);
  std::array<std::uint8_t, plc_io::modbus::max_adu_bytes> out{};
  const std::uint16_t values[] = {0x1234, 0xABCD};
  const auto n = plc_io::modbus::read_reply(res.request, values, out);
  CHECK(std::vector<std::uint8_t>(out.begin(), out.begin() + static_cast<long>(n)) ==
        adu(0x0102, 0, 7, 1, {4, 4, 0x12, 0x34, 0xAB, 0xCD}));
  const auto w = plc_io::modbus::check_frame(req(9, 1, {16, 0, 1, 0, 2, 4, 0, 7, 0, 8}), cell_policy());
  const auto m = plc_io::modbus::write_reply(w.request, out);
  CHECK(std::vector<std::uint8_t>(out.begin(), out.begin() + static_cast<long>(m)) == req(9, 1, {16, 0, 1, 0, 2}));
}
