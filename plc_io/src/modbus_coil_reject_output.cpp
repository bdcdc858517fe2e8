#include "plc_io/modbus_coil_reject_output.hpp"

namespace plc_io {

std::string validate(const ModbusCoilConfig& c) { return validate(c.link); }

ModbusCoilRejectOutput::ModbusCoilRejectOutput(ModbusCoilConfig config, Clock& clock)
    : config_(std::move(config)), levels_(levels_of(config_.energise)), clock_(clock), link_(config_.link, clock) {}

std::string ModbusCoilRejectOutput::name() const {
  return "modbus coil " + std::to_string(config_.coil) + " at " + link_.endpoint();
}

IoStatus ModbusCoilRejectOutput::open() { return link_.write_coil(config_.coil, value_of(levels_.resting)); }

void ModbusCoilRejectOutput::close() {
  if (link_.connected()) (void)link_.write_coil(config_.coil, value_of(false));  // de-energised: the safe level
  link_.disconnect();
}

IoStatus ModbusCoilRejectOutput::pulse(TimeNs now, TimeNs length_ns) {
  if (auto st = link_.write_coil(config_.coil, value_of(levels_.reject)); !st.ok()) return st;
  clock_.sleep_until(now + length_ns);
  auto st = link_.write_coil(config_.coil, value_of(levels_.resting));
  if (!st.ok()) {  // once more at once: the resting level matters more than the rate limit
    link_.allow_immediate_reconnect();
    st = link_.write_coil(config_.coil, value_of(levels_.resting));
  }
  return st;
}

}  // namespace plc_io
