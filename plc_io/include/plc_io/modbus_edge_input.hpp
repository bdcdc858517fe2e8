#pragma once
// A digital input on a remote Modbus device (discrete input, function 02), polled: the reject
// confirmation sensor when it is wired to remote I/O. poll() reads the bit and reports each
// rising edge stamped with the poll's time (resolution = the poll period).
#include <vector>

#include "plc_io/confirm_input.hpp"
#include "plc_io/modbus_link.hpp"

namespace plc_io {

struct ModbusEdgeInputConfig {
  ModbusLinkConfig link;
  std::uint16_t address = 0;
  bool active_value = true;  // the input value that means "confirmed"
};

std::string validate(const ModbusEdgeInputConfig& c);

class ModbusEdgeInput final : public ConfirmInput {
 public:
  ModbusEdgeInput(ModbusEdgeInputConfig config, const Clock& clock)
      : config_(std::move(config)), link_(config_.link, clock) {}
  std::string name() const override;
  IoStatus open() override;
  void close() override { link_.disconnect(); }
  // Reads the input once; appends `now` to `edges` if it became active since the last poll.
  IoStatus poll(TimeNs now, std::vector<TimeNs>& edges) override;

 private:
  ModbusEdgeInputConfig config_;
  ModbusLink link_;
  bool last_active_ = false;
};

}  // namespace plc_io
