// The confirm fault as the PLC sees it: a jammed arm's missing confirmations show in the map
// (status bits 5 and 9, fault code 2, count_confirm_faults), and the PLC's clear-fault bit, by
// its handshake, clears them. The PLC here is libmodbus's client on loopback.
#include <doctest/doctest.h>

#include "cell/services/plc_link.hpp"
#include "plc_client.hpp"
#include "short_run.hpp"

namespace reg = plc_io::reg;
using plc_io::bit;
using plc_io::ControlBit;
using plc_io::StatusBit;
using test_plc::Plc;
using test_plc::u32_at;

TEST_CASE("the PLC sees the confirm fault and its count, and clears it with the clear-fault handshake") {
  constexpr std::uint64_t jammed = 2;
  cell::app::SimRunOptions o = short_run("gear", 24, 22);
  o.faults.arm_jammed_from_pulse = 2;
  o.faults.arm_jammed_pulses = jammed;
  o.modbus_port = free_port();
  Plc plc(o.modbus_port);
  enum class Step { wait_fault, wait_ack, cleared } step = Step::wait_fault;
  bool connected = false, refaulted = false;
  o.each_cycle = [&](cell::line::CellLoop& loop) {
    if (!connected) connected = plc.connect();  // the server is up once the run has started
    if (!connected) return;
    const auto r = plc.read();
    const bool fault_bits = (r[reg::status] & bit(StatusBit::reject_confirm_fault)) != 0;
    if (step == Step::wait_fault && loop.counters().rejects_unconfirmed == jammed) {
      CHECK(fault_bits);
      CHECK((r[reg::status] & bit(StatusBit::fault)) != 0);
      CHECK(r[reg::fault_code] == cell::services::kFaultRejectConfirm);
      CHECK(u32_at(r, reg::count_confirm_faults) == jammed);
      plc.control(bit(ControlBit::clear_fault));
      step = Step::wait_ack;
    } else if (step == Step::wait_ack && (r[reg::ack] & bit(ControlBit::clear_fault)) != 0) {
      CHECK_FALSE(fault_bits);  // cleared in the snapshot that acknowledges the request
      CHECK(r[reg::fault_code] == 0);
      CHECK(u32_at(r, reg::count_confirm_faults) == jammed);  // the count stays: nothing is lost
      plc.control(0);
      step = Step::cleared;
    } else if (step == Step::cleared) {
      refaulted = refaulted || fault_bits;
      CHECK(u32_at(r, reg::count_rejects_confirmed) == loop.counters().rejects_confirmed);
    }
  };
  const auto run = cell::app::run_simulated_line(o, false);
  REQUIRE(connected);
  CHECK(step == Step::cleared);
  CHECK_FALSE(refaulted);  // the freed arm is confirmed again
  REQUIRE(run.tables.size() == 1);
  CHECK(run.tables[0].counters.rejects_unconfirmed == jammed);
  CHECK(run.tables[0].counters.rejects_confirmed == run.tables[0].counters.rejects_fired - jammed);
}
