#include <doctest/doctest.h>

#include <array>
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
    CHECK(v[reg::map_version] == 1);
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
  s.fault_code = 42;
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
  CHECK(v[reg::fault_code] == 42);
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
