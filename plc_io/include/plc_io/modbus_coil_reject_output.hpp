#pragma once
// The reject arm as a coil on a remote Modbus TCP I/O device. pulse() writes the coil active,
// sleeps (absolute time, through the Clock) for the pulse length, and writes it inactive; a lost
// link is reconnected on the next pulse. close() leaves the coil at its inactive level.
#include "plc_io/modbus_link.hpp"
#include "plc_io/reject_output.hpp"

namespace plc_io {

struct ModbusCoilConfig {
  ModbusLinkConfig link;
  std::uint16_t coil = 0;
  bool active_value = true;  // the coil value that fires the arm
};

std::string validate(const ModbusCoilConfig& c);

class ModbusCoilRejectOutput final : public RejectOutput {
 public:
  ModbusCoilRejectOutput(ModbusCoilConfig config, Clock& clock);
  std::string name() const override;
  IoStatus open() override;
  void close() override;
  IoStatus pulse(TimeNs now, TimeNs length_ns) override;

 private:
  ModbusCoilConfig config_;
  Clock& clock_;
  ModbusLink link_;
};

}  // namespace plc_io
