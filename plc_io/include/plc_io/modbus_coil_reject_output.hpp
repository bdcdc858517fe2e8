#pragma once
// The reject arm as a coil on a remote Modbus TCP I/O device. pulse() writes the coil to its
// reject level, sleeps (absolute time, through the Clock) for the pulse length, and writes it back
// to rest; a lost link is reconnected on the next pulse. close() leaves the coil de-energised.
// Energise::to_pass holds it energised between pulses: set the device's own communication
// watchdog (most remote I/O has one) to drop its outputs when the link is lost, so a dead cell
// or a cut cable de-energises the coil.
#include "plc_io/modbus_link.hpp"
#include "plc_io/reject_output.hpp"

namespace plc_io {

struct ModbusCoilConfig {
  ModbusLinkConfig link;
  std::uint16_t coil = 0;
  bool active_value = true;  // the coil value that energises the output
  Energise energise = Energise::to_reject;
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
  bool value_of(bool energised) const { return energised == config_.active_value; }
  ModbusCoilConfig config_;
  OutputLevels levels_;
  Clock& clock_;
  ModbusLink link_;
};

}  // namespace plc_io
