#include "plc_io/modbus_edge_input.hpp"

namespace plc_io {

std::string validate(const ModbusEdgeInputConfig& c) { return validate(c.link); }

std::string ModbusEdgeInput::name() const {
  return "modbus discrete input " + std::to_string(config_.address) + " at " + link_.endpoint();
}

IoStatus ModbusEdgeInput::open() {
  bool value = false;
  if (auto st = link_.read_discrete_input(config_.address, value); !st.ok()) return st;
  last_active_ = value == config_.active_value;  // a sensor already active at start is no edge
  return IoStatus::success();
}

IoStatus ModbusEdgeInput::poll(TimeNs now, std::vector<TimeNs>& edges) {
  bool value = false;
  if (auto st = link_.read_discrete_input(config_.address, value); !st.ok()) return st;
  const bool active = value == config_.active_value;
  if (active && !last_active_) edges.push_back(now);
  last_active_ = active;
  return IoStatus::success();
}

}  // namespace plc_io
