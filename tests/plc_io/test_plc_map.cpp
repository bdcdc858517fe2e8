#include <doctest/doctest.h>

#include <array>
#include <limits>
#include <vector>

#include "plc_io/plc_map.hpp"

using namespace plc_io;
namespace mb = plc_io::modbus;

namespace {

void write_regs(PlcMap& map, std::uint16_t address, std::vector<std::uint16_t> values, TimeNs now = 0) {
  mb::Request r;
  r.function = values.size() == 1 ? mb::Function::write_single_register : mb::Function::write_multiple_registers;
  r.address = address;
  r.quantity = static_cast<std::uint16_t>(values.size());
  for (std::size_t i = 0; i < values.size(); ++i) r.values[i] = values[i];
  std::array<std::uint8_t, mb::max_adu_bytes> reply{};
  REQUIRE(map.execute(r, now, reply) == 12);
}

std::vector<std::uint16_t> read_regs(PlcMap& map, mb::Function f, std::uint16_t address, std::uint16_t n,
                                     TimeNs now = 0) {
  mb::Request r;
  r.function = f;
  r.address = address;
  r.quantity = n;
  std::array<std::uint8_t, mb::max_adu_bytes> reply{};
  const auto len = map.execute(r, now, reply);
  REQUIRE(len == 9u + 2u * n);
  std::vector<std::uint16_t> v;
  for (std::size_t i = 0; i < n; ++i) v.push_back(static_cast<std::uint16_t>(reply[9 + 2 * i] << 8 | reply[10 + 2 * i]));
  return v;
}

std::vector<std::uint16_t> inputs(PlcMap& map, TimeNs now = 0) {
  return read_regs(map, mb::Function::read_input_registers, 0, reg::input_count, now);
}

std::uint32_t u32_at(const std::vector<std::uint16_t>& v, std::uint16_t a, WordOrder o = WordOrder::high_first) {
  const std::array<std::uint16_t, 2> w{v[a], v[a + 1u]};
  return get_u32(w, o);
}

bool has(std::uint16_t word, auto b) { return (word & bit(b)) != 0; }

InspectionResult result(std::uint32_t seq, Verdict v, RejectReason why = RejectReason::none) {
  InspectionResult r;
  r.sequence = seq;
  r.verdict = v;
  r.reason = why;
  r.score = 0.5f + static_cast<float>(seq) / 100.0f;
  r.x_mm = 10.25f;
  r.y_mm = -3.5f;
  r.angle_deg = 45.0f;
  r.processing_time_us = 1234;
  r.belt_at_capture_mm = 1000.05;
  return r;
}

}  // namespace

TEST_CASE("the map publishes its known test values at fixed addresses in the configured word order") {
  for (auto order : {WordOrder::high_first, WordOrder::low_first}) {
    PlcMap map(PlcMapConfig{order, 0, 1});
    const auto v = inputs(map);
    CHECK(v[reg::map_version] == 3);
    CHECK(v[reg::test_u16] == 0x1234);
    CHECK(u32_at(v, reg::test_u32, order) == 0x12345678u);
    CHECK(v[reg::test_u32] == (order == WordOrder::high_first ? 0x1234 : 0x5678));
    const std::array<std::uint16_t, 2> f{v[reg::test_f32], v[reg::test_f32 + 1]};
    CHECK(get_f32(f, order) == 1234.5f);
  }
}

TEST_CASE("the holding mirror equals the input registers") {
  PlcMap map(PlcMapConfig{});
  CellSnapshot s;
  s.ready = true;
  s.counters.total = 70000;
  s.active_recipe = 3;
  map.publish(s, {}, 0);
  CHECK(read_regs(map, mb::Function::read_holding_registers, reg::mirror_base, reg::input_count) == inputs(map));
}

TEST_CASE("snapshot fields land at their documented addresses") {
  PlcMap map(PlcMapConfig{});
  CellSnapshot s;
  s.ready = s.online = s.reject_armed = true;
  s.active_recipe = 7;
  s.sequence = 0x00010002;
  s.counters = {100000, 60000, 40000, 1, 2, 3, 4, 5, 39990, 39980, 10};
  s.belt_speed_mm_s = 250.0f;
  const auto r = result(0x00010002, Verdict::reject, RejectReason::defect);
  map.publish(s, std::span(&r, 1), 0);
  const auto v = inputs(map);
  CHECK(has(v[reg::status], StatusBit::ready));
  CHECK(has(v[reg::status], StatusBit::online));
  CHECK(has(v[reg::status], StatusBit::reject_armed));
  CHECK(has(v[reg::status], StatusBit::result_valid));
  CHECK_FALSE(has(v[reg::status], StatusBit::last_part_passed));
  CHECK_FALSE(has(v[reg::status], StatusBit::fault));
  CHECK(v[reg::fault_code] == 0);
  CHECK(v[reg::active_recipe] == 7);
  CHECK(v[reg::heartbeat] == 1);
  CHECK(v[reg::results_pending] == 1);
  CHECK(u32_at(v, reg::inspection_sequence) == 0x00010002u);
  CHECK(u32_at(v, reg::result_sequence) == 0x00010002u);
  CHECK(v[reg::result_verdict] == 2);
  CHECK(v[reg::result_reason] == 3);
  CHECK(u32_at(v, reg::result_processing_us) == 1234u);
  CHECK(u32_at(v, reg::result_belt_0p1mm) == 10000u);
  CHECK(u32_at(v, reg::count_total) == 100000u);
  CHECK(u32_at(v, reg::count_accepts) == 60000u);
  CHECK(u32_at(v, reg::count_rejects) == 40000u);
  CHECK(u32_at(v, reg::count_no_match) == 1u);
  CHECK(u32_at(v, reg::count_size) == 4u);
  CHECK(u32_at(v, reg::count_not_inspected) == 5u);
  CHECK(u32_at(v, reg::count_rejects_fired) == 39990u);
  CHECK(u32_at(v, reg::count_rejects_confirmed) == 39980u);
  CHECK(u32_at(v, reg::count_confirm_faults) == 10u);
  const std::array<std::uint16_t, 2> x{v[reg::result_x_mm], v[reg::result_x_mm + 1]};
  CHECK(get_f32(x, WordOrder::high_first) == 10.25f);
  const std::array<std::uint16_t, 2> b{v[reg::belt_speed_mm_s], v[reg::belt_speed_mm_s + 1]};
  CHECK(get_f32(b, WordOrder::high_first) == 250.0f);
}

TEST_CASE("the result FIFO holds 8, shows the oldest, pops on each acknowledge edge, and latches overrun") {
  PlcMap map(PlcMapConfig{});
  std::vector<InspectionResult> rs;
  for (std::uint32_t i = 1; i <= 10; ++i) rs.push_back(result(i, i % 2 ? Verdict::accept : Verdict::reject));
  CellSnapshot s;
  s.sequence = 10;
  map.publish(s, rs, 0);
  auto v = inputs(map);
  CHECK(v[reg::results_pending] == 8);
  CHECK(has(v[reg::status], StatusBit::results_overrun));
  CHECK(u32_at(v, reg::count_results_overrun) == 2u);
  for (std::uint32_t expect = 1; expect <= 8; ++expect) {
    v = inputs(map);
    CAPTURE(expect);
    CHECK(u32_at(v, reg::result_sequence) == expect);
    CHECK(has(v[reg::status], StatusBit::last_part_passed) == (expect % 2 == 1));
    write_regs(map, reg::control, {bit(ControlBit::result_ack)});
    CHECK(has(inputs(map)[reg::ack], ControlBit::result_ack));
    write_regs(map, reg::control, {0});
    CHECK_FALSE(has(inputs(map)[reg::ack], ControlBit::result_ack));
  }
  v = inputs(map);
  CHECK(v[reg::results_pending] == 0);
  CHECK_FALSE(has(v[reg::status], StatusBit::result_valid));
  CHECK(u32_at(v, reg::result_sequence) == 10u);  // the latest result stays readable
  // overrun latches until clear fault is taken and published
  CHECK(has(v[reg::status], StatusBit::results_overrun));
  write_regs(map, reg::control, {bit(ControlBit::clear_fault)});
  CHECK(map.take_commands(0).clear_fault);
  CHECK(has(inputs(map)[reg::status], StatusBit::results_overrun));
  map.publish(s, {}, 0);
  v = inputs(map);
  CHECK_FALSE(has(v[reg::status], StatusBit::results_overrun));
  CHECK(has(v[reg::ack], ControlBit::clear_fault));
}

TEST_CASE("holding the acknowledge bit set pops only one result") {
  PlcMap map(PlcMapConfig{});
  std::vector<InspectionResult> rs{result(1, Verdict::accept), result(2, Verdict::accept), result(3, Verdict::accept)};
  map.publish(CellSnapshot{}, rs, 0);
  write_regs(map, reg::control, {bit(ControlBit::result_ack)});
  write_regs(map, reg::control, {bit(ControlBit::result_ack)});
  CHECK(inputs(map)[reg::results_pending] == 2);
}

TEST_CASE("reset counters: delivered once, acknowledged in the same snapshot as the reset counters") {
  PlcMap map(PlcMapConfig{});
  CellSnapshot s;
  s.counters.total = 50;
  map.publish(s, {}, 0);
  write_regs(map, reg::control, {bit(ControlBit::reset_counters)});
  CHECK_FALSE(has(inputs(map)[reg::ack], ControlBit::reset_counters));
  auto c = map.take_commands(0);
  CHECK(c.reset_counters);
  CHECK_FALSE(map.take_commands(0).reset_counters);  // an edge is delivered once
  CHECK_FALSE(has(inputs(map)[reg::ack], ControlBit::reset_counters));
  s.counters.total = 0;
  map.publish(s, {}, 0);
  auto v = inputs(map);
  CHECK(has(v[reg::ack], ControlBit::reset_counters));
  CHECK(u32_at(v, reg::count_total) == 0u);
  write_regs(map, reg::control, {0});
  CHECK_FALSE(has(inputs(map)[reg::ack], ControlBit::reset_counters));
  map.publish(s, {}, 0);
  CHECK_FALSE(map.take_commands(0).reset_counters);
}

TEST_CASE("recipe change: requested number delivered, busy until reported, then done or failed with ack") {
  PlcMap map(PlcMapConfig{});
  write_regs(map, reg::requested_recipe, {12});
  write_regs(map, reg::control, {bit(ControlBit::execute_recipe_change)});
  CHECK(has(inputs(map)[reg::status], StatusBit::busy));
  auto c = map.take_commands(0);
  REQUIRE(c.recipe_change.has_value());
  CHECK(*c.recipe_change == 12);
  map.publish(CellSnapshot{}, {}, 0);
  auto v = inputs(map);
  CHECK(has(v[reg::status], StatusBit::busy));
  CHECK_FALSE(has(v[reg::ack], ControlBit::execute_recipe_change));
  map.report_recipe_change(true);
  CellSnapshot s;
  s.active_recipe = 12;
  map.publish(s, {}, 0);
  v = inputs(map);
  CHECK(has(v[reg::ack], ControlBit::execute_recipe_change));
  CHECK(has(v[reg::status], StatusBit::recipe_change_done));
  CHECK_FALSE(has(v[reg::status], StatusBit::recipe_change_failed));
  CHECK_FALSE(has(v[reg::status], StatusBit::busy));
  CHECK(v[reg::active_recipe] == 12);
  write_regs(map, reg::control, {0});
  v = inputs(map);
  CHECK_FALSE(has(v[reg::ack], ControlBit::execute_recipe_change));
  CHECK(has(v[reg::status], StatusBit::recipe_change_done));  // stays until the next request
  // a failing one
  write_regs(map, reg::requested_recipe, {999});
  write_regs(map, reg::control, {bit(ControlBit::execute_recipe_change)});
  CHECK_FALSE(has(inputs(map)[reg::status], StatusBit::recipe_change_done));
  CHECK(*map.take_commands(0).recipe_change == 999);
  map.report_recipe_change(false);
  map.publish(s, {}, 0);
  v = inputs(map);
  CHECK(has(v[reg::status], StatusBit::recipe_change_failed));
  CHECK(has(v[reg::ack], ControlBit::execute_recipe_change));
  CHECK(v[reg::active_recipe] == 12);
}

TEST_CASE("level bits: online request and reject inhibit are mirrored once the cell has taken them") {
  PlcMap map(PlcMapConfig{});
  write_regs(map, reg::control, {bit(ControlBit::online_request) | bit(ControlBit::reject_inhibit)});
  auto c = map.take_commands(0);
  CHECK(c.online_request);
  CHECK(c.reject_inhibit);
  CHECK(inputs(map)[reg::ack] == 0);
  map.publish(CellSnapshot{}, {}, 0);
  CHECK(inputs(map)[reg::ack] == (bit(ControlBit::online_request) | bit(ControlBit::reject_inhibit)));
  write_regs(map, reg::control, {bit(ControlBit::online_request)});
  CHECK_FALSE(map.take_commands(0).reject_inhibit);
  map.publish(CellSnapshot{}, {}, 0);
  CHECK(inputs(map)[reg::ack] == bit(ControlBit::online_request));
}

TEST_CASE("the PLC watchdog expires when the heartbeat stops changing for the configured time") {
  PlcMap map(PlcMapConfig{WordOrder::high_first, ns_from_ms(300), 1}, 0);
  CHECK_FALSE(map.take_commands(ns_from_ms(250)).watchdog_expired);
  CHECK(map.take_commands(ns_from_ms(301)).watchdog_expired);
  CHECK(has(inputs(map, ns_from_ms(301))[reg::status], StatusBit::plc_watchdog_expired));
  write_regs(map, reg::plc_heartbeat, {1}, ns_from_ms(400));
  CHECK_FALSE(map.take_commands(ns_from_ms(650)).watchdog_expired);
  write_regs(map, reg::plc_heartbeat, {1}, ns_from_ms(650));  // same value: not a beat
  CHECK(map.take_commands(ns_from_ms(701)).watchdog_expired);
  write_regs(map, reg::plc_heartbeat, {2}, ns_from_ms(702));
  CHECK_FALSE(map.take_commands(ns_from_ms(703)).watchdog_expired);
}

TEST_CASE("a disabled watchdog never expires") {
  PlcMap map(PlcMapConfig{});
  CHECK_FALSE(map.take_commands(ns_from_s(3600)).watchdog_expired);
}

TEST_CASE("the PLC's belt speed is decoded in the configured word order once written") {
  PlcMap map(PlcMapConfig{WordOrder::low_first, 0, 1});
  CHECK_FALSE(map.take_commands(0).belt_speed_mm_s.has_value());
  std::array<std::uint16_t, 2> w{};
  put_f32(w, 333.25f, WordOrder::low_first);
  write_regs(map, reg::plc_belt_speed_mm_s, {w[0], w[1]});
  CHECK(map.take_commands(0).belt_speed_mm_s.value() == 333.25f);
  CHECK(read_regs(map, mb::Function::read_holding_registers, 3, 2) == std::vector<std::uint16_t>{w[0], w[1]});
}

TEST_CASE("the heartbeat counts publishes and wraps at 16 bits") {
  PlcMap map(PlcMapConfig{});
  for (int i = 0; i < 65537; ++i) map.publish(CellSnapshot{}, {}, 0);
  CHECK(inputs(map)[reg::heartbeat] == 1);
}

namespace {

// A write as the checker passes it on; returns the reply (12 bytes, or a 9-byte exception).
std::vector<std::uint8_t> write_request(PlcMap& map, mb::Function f, std::uint16_t address,
                                        std::vector<std::uint16_t> values, TimeNs now = 0) {
  mb::Request r;
  r.transaction_id = 77;
  r.unit_id = 1;
  r.function = f;
  r.address = address;
  r.quantity = static_cast<std::uint16_t>(values.size());
  for (std::size_t i = 0; i < values.size(); ++i) r.values[i] = values[i];
  std::array<std::uint8_t, mb::max_adu_bytes> reply{};
  const auto n = map.execute(r, now, reply);
  return {reply.begin(), reply.begin() + static_cast<std::ptrdiff_t>(n)};
}

std::array<std::uint16_t, 2> f32_words(float v, WordOrder o = WordOrder::high_first) {
  std::array<std::uint16_t, 2> w{};
  put_f32(w, v, o);
  return w;
}

bool is_exception(const std::vector<std::uint8_t>& reply, std::uint8_t code) {
  return reply.size() == 9 && (reply[7] & 0x80) != 0 && reply[8] == code;
}

}  // namespace

TEST_CASE("a belt speed is taken only from one function 16 of both registers") {
  PlcMap map(PlcMapConfig{});
  const auto w = f32_words(250.0f);
  CHECK(is_exception(write_request(map, mb::Function::write_single_register, 3, {w[0]}), 2));
  CHECK(is_exception(write_request(map, mb::Function::write_single_register, 4, {w[1]}), 2));
  CHECK(is_exception(write_request(map, mb::Function::write_multiple_registers, 3, {w[0]}), 2));
  CHECK(is_exception(write_request(map, mb::Function::write_multiple_registers, 4, {w[1]}), 2));
  CHECK(is_exception(write_request(map, mb::Function::write_multiple_registers, 2, {1, w[0]}), 2));
  CHECK_FALSE(map.take_commands(0).belt_speed_mm_s.has_value());
  CHECK(read_regs(map, mb::Function::read_holding_registers, 3, 2) == std::vector<std::uint16_t>{0, 0});
  CHECK(write_request(map, mb::Function::write_multiple_registers, 3, {w[0], w[1]}).size() == 12);
  CHECK(map.take_commands(0).belt_speed_mm_s.value() == 250.0f);
  const auto w2 = f32_words(400.5f);
  CHECK(write_request(map, mb::Function::write_multiple_registers, 2, {9, w2[0], w2[1]}).size() == 12);
  const auto c = map.take_commands(0);
  CHECK(c.belt_speed_mm_s.value() == 400.5f);
  CHECK(c.plc_heartbeat == 9);
  CHECK(u32_at(inputs(map), reg::count_writes_refused) == 5u);
}

TEST_CASE("a belt speed that is not finite, not positive or over the maximum is refused whole") {
  PlcMapConfig cfg;
  cfg.max_belt_speed_mm_s = 3000.0f;
  for (const WordOrder order : {WordOrder::high_first, WordOrder::low_first}) {
    cfg.word_order = order;
    PlcMap map(cfg);
    const auto good = f32_words(1200.0f, order);
    REQUIRE(write_request(map, mb::Function::write_multiple_registers, 3, {good[0], good[1]}).size() == 12);
    const float bad[] = {std::numeric_limits<float>::quiet_NaN(), -std::numeric_limits<float>::quiet_NaN(),
                         std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity(),
                         0.0f, -0.0f, -1.0f, 3000.5f, 1e30f};
    int refused = 0;
    for (float v : bad) {
      CAPTURE(v);
      const auto w = f32_words(v, order);
      // With the control bit in the same request: a refused request changes nothing at all.
      const auto reply = write_request(map, mb::Function::write_multiple_registers, 0,
                                       {bit(ControlBit::online_request), 0, 0, w[0], w[1]});
      CHECK(is_exception(reply, 3));
      ++refused;
      const auto c = map.take_commands(0);
      CHECK(c.belt_speed_mm_s.value() == 1200.0f);
      CHECK_FALSE(c.online_request);
    }
    const auto top = f32_words(3000.0f, order);
    CHECK(write_request(map, mb::Function::write_multiple_registers, 3, {top[0], top[1]}).size() == 12);
    CHECK(map.take_commands(0).belt_speed_mm_s.value() == 3000.0f);
    CHECK(u32_at(inputs(map), reg::count_writes_refused, order) == static_cast<std::uint32_t>(refused));
  }
}

TEST_CASE("control and requested recipe written in one request switch to that recipe") {
  PlcMap map(PlcMapConfig{});
  write_regs(map, reg::requested_recipe, {3});
  // One function 16: control (execute recipe change) first, the requested recipe after it.
  REQUIRE(write_request(map, mb::Function::write_multiple_registers, 0,
                        {bit(ControlBit::execute_recipe_change), 12}).size() == 12);
  const auto c = map.take_commands(0);
  REQUIRE(c.recipe_change.has_value());
  CHECK(*c.recipe_change == 12);
  // The same values written one after the other give the same answer.
  PlcMap apart(PlcMapConfig{});
  write_regs(apart, reg::requested_recipe, {3});
  write_regs(apart, reg::requested_recipe, {12});
  write_regs(apart, reg::control, {bit(ControlBit::execute_recipe_change)});
  CHECK(*apart.take_commands(0).recipe_change == 12);
}

TEST_CASE("one request with the heartbeat and control beats once and acts once") {
  PlcMap map(PlcMapConfig{WordOrder::high_first, ns_from_ms(100), 1}, 0);
  REQUIRE(write_request(map, mb::Function::write_multiple_registers, 0,
                        {bit(ControlBit::reset_counters), 0, 1}, ns_from_ms(90)).size() == 12);
  auto c = map.take_commands(ns_from_ms(150));
  CHECK(c.reset_counters);
  CHECK_FALSE(c.watchdog_expired);  // the beat at 90 ms counted
  CHECK_FALSE(map.take_commands(ns_from_ms(160)).reset_counters);  // one edge, one delivery
}

TEST_CASE("reject inhibit: every change is counted and the inhibited level shows as a status bit") {
  PlcMap map(PlcMapConfig{});
  CHECK_FALSE(map.reject_inhibit_requested());
  for (int i = 0; i < 3; ++i) {
    write_regs(map, reg::control, {bit(ControlBit::reject_inhibit)});
    CHECK(map.reject_inhibit_requested());
    map.take_commands(0);
    map.publish(CellSnapshot{}, {}, 0);
    CHECK(has(inputs(map)[reg::status], StatusBit::reject_inhibited));
    write_regs(map, reg::control, {bit(ControlBit::reject_inhibit) | bit(ControlBit::online_request)});
    write_regs(map, reg::control, {0});
    map.take_commands(0);
    map.publish(CellSnapshot{}, {}, 0);
    CHECK_FALSE(has(inputs(map)[reg::status], StatusBit::reject_inhibited));
  }
  CHECK(u32_at(inputs(map), reg::count_reject_inhibit_changes) == 6u);
  // Reset counters does not clear it: a writer cannot hide that it switched rejects off.
  write_regs(map, reg::control, {bit(ControlBit::reset_counters)});
  map.take_commands(0);
  map.publish(CellSnapshot{}, {}, 0);
  CHECK(u32_at(inputs(map), reg::count_reject_inhibit_changes) == 6u);
}

TEST_CASE("the fault table: bits, counters and the first active code in priority order") {
  PlcMap map(PlcMapConfig{});
  CellSnapshot s;
  s.faults.set(FaultCode::head, true, 4);
  s.faults.set(FaultCode::reject_too_late, true, 2);
  s.faults.set(FaultCode::frames_dropped, false, 17);
  map.publish(s, {}, 0);
  auto v = inputs(map);
  CHECK(has(v[reg::status], StatusBit::fault));
  CHECK(v[reg::fault_code] == static_cast<std::uint16_t>(FaultCode::reject_too_late));
  CHECK(v[reg::fault_bits] == ((1u << 8) | (1u << 6)));
  CHECK(v[reg::fault_code_count_reg] == fault_code_count);
  auto count = [&](FaultCode c) { return u32_at(v, static_cast<std::uint16_t>(reg::count_faults + 2 * (static_cast<int>(c) - 1))); };
  CHECK(count(FaultCode::head) == 4u);
  CHECK(count(FaultCode::reject_too_late) == 2u);
  CHECK(count(FaultCode::frames_dropped) == 17u);
  CHECK(count(FaultCode::camera) == 0u);
  // Every code, alone, is what register 8 shows; each one above it in priority wins over it.
  for (std::size_t i = 0; i < fault_code_count; ++i) {
    CellSnapshot one;
    one.faults.set_active(fault_priority[i], true);
    if (i + 1 < fault_code_count) one.faults.set_active(fault_priority[i + 1], true);
    map.publish(one, {}, 0);
    v = inputs(map);
    CHECK(v[reg::fault_code] == static_cast<std::uint16_t>(fault_priority[i]));
    CHECK(has(v[reg::status], StatusBit::fault));
  }
  map.publish(CellSnapshot{}, {}, 0);
  v = inputs(map);
  CHECK(v[reg::fault_code] == 0);
  CHECK(v[reg::fault_bits] == 0);
  CHECK_FALSE(has(v[reg::status], StatusBit::fault));
}

TEST_CASE("the fault priority lists every code once") {
  std::array<int, fault_code_count + 1> seen{};
  for (FaultCode c : fault_priority) ++seen[static_cast<std::size_t>(c)];
  CHECK(seen[0] == 0);
  for (std::size_t i = 1; i <= fault_code_count; ++i) CHECK(seen[i] == 1);
}

TEST_CASE("the PLC watchdog is fault code 1, counted once per expiry, and the safe state shows") {
  PlcMap map(PlcMapConfig{WordOrder::high_first, ns_from_ms(100), 1}, 0);
  CellSnapshot s;
  s.faults.set(FaultCode::camera, true, 1);
  map.publish(s, {}, ns_from_ms(50));
  CHECK(inputs(map, ns_from_ms(50))[reg::fault_code] == static_cast<std::uint16_t>(FaultCode::camera));
  s.safe_state = true;
  map.publish(s, {}, ns_from_ms(150));
  auto v = inputs(map, ns_from_ms(150));
  CHECK(v[reg::fault_code] == static_cast<std::uint16_t>(FaultCode::plc_watchdog));
  CHECK(has(v[reg::status], StatusBit::safe_state));
  CHECK(has(v[reg::status], StatusBit::plc_watchdog_expired));
  write_regs(map, reg::plc_heartbeat, {1}, ns_from_ms(160));
  v = inputs(map, ns_from_ms(170));
  CHECK(v[reg::fault_code] == static_cast<std::uint16_t>(FaultCode::camera));
  v = inputs(map, ns_from_ms(300));  // expired again
  CHECK(u32_at(v, reg::count_faults) == 2u);
}
