// The field devices a FieldIoConfig names, built behind their plc_io interfaces: a real backend
// or the simulator's twin, chosen here once, so the loop has no `if (sim)`.
#include "cell/app/field_io.hpp"

#include <stdexcept>

namespace cell::app {

// The line, as the commands and the composition root speak of it.
using namespace cell::line;
namespace {

// Footage has no arm: a pulse goes nowhere and always succeeds, so the run still counts what it
// would have fired.
class NoRejectOutput final : public plc_io::RejectOutput {
 public:
  std::string name() const override { return "no-reject-output"; }
  plc_io::IoStatus open() override { return plc_io::IoStatus::success(); }
  void close() override {}
  plc_io::IoStatus pulse(plc_io::TimeNs, plc_io::TimeNs) override { return plc_io::IoStatus::success(); }
};

sim::Line& the_line(sim::Line* line, const char* device) {
  // The line file refuses a sim device beside another camera; this is the programmer's check.
  if (line == nullptr) throw std::logic_error(std::string(device) + ": kind sim needs the simulated line");
  return *line;
}

std::unique_ptr<plc_io::RejectOutput> make_reject(const FieldIoConfig& io, sim::Line* line, plc_io::Clock& clock,
                                                  const sim::SimFaults& faults) {
  switch (io.reject) {
    case RejectOutputKind::gpio: return std::make_unique<plc_io::GpioRejectOutput>(io.reject_gpio, clock, io.energise);
    case RejectOutputKind::modbus_coil: {
      plc_io::ModbusCoilConfig coil = io.reject_coil;
      coil.energise = io.energise;
      return std::make_unique<plc_io::ModbusCoilRejectOutput>(coil, clock);
    }
    case RejectOutputKind::none: return std::make_unique<NoRejectOutput>();
    case RejectOutputKind::sim: break;
  }
  return std::make_unique<sim::SimRejectArm>(the_line(line, "reject_output"), faults);
}

std::unique_ptr<plc_io::ConfirmInput> make_confirm(const FieldIoConfig& io, sim::Line* line,
                                                   const plc_io::Clock& clock, const sim::SimFaults& faults) {
  switch (io.confirm) {
    case ConfirmInputKind::gpio: return std::make_unique<plc_io::GpioEdgeInput>(io.confirm_gpio, clock);
    case ConfirmInputKind::modbus_input: return std::make_unique<plc_io::ModbusEdgeInput>(io.confirm_modbus, clock);
    case ConfirmInputKind::none: return nullptr;
    case ConfirmInputKind::sim: break;
  }
  return std::make_unique<sim::SimRejectConfirm>(the_line(line, "confirm_input"), faults);
}

// The simulated light barrier sits upstream_mm before the simulated camera's view (its optical
// axis at the image centre).
std::unique_ptr<plc_io::ConfirmInput> make_part_sensor(const FieldIoConfig& io, sim::Line* line, const plc_io::Clock& clock) {
  switch (io.part_sensor) {
    case PartSensorKind::gpio: return std::make_unique<plc_io::GpioEdgeInput>(io.part_sensor_gpio, clock);
    case PartSensorKind::modbus_input: return std::make_unique<plc_io::ModbusEdgeInput>(io.part_sensor_modbus, clock);
    case PartSensorKind::none: return nullptr;
    case PartSensorKind::sim: break;
  }
  const sim::Line& l = the_line(line, "part_sensor");
  const double view_entry_mm = -l.config().width_px / 2.0 / l.config().px_per_mm;
  return std::make_unique<sim::SimPartSensor>(l, view_entry_mm - io.part_sensor_upstream_mm);
}

std::unique_ptr<plc_io::BeltPosition> make_belt(const FieldIoConfig& io, sim::Line* line,
                                                plc_io::Clock& clock, const sim::SimFaults& faults,
                                                std::unique_ptr<plc_io::BeltPosition> recorded) {
  switch (io.encoder) {
    case EncoderKind::recorded:
      if (!recorded) throw std::runtime_error("encoder.kind recorded: the footage's sidecar records no belt travel");
      return recorded;
    case EncoderKind::quadrature: return std::make_unique<plc_io::GpioQuadratureEncoder>(io.quadrature, clock);
    case EncoderKind::modbus_counter: return std::make_unique<plc_io::ModbusCounterEncoder>(io.counter, clock);
    case EncoderKind::configured_speed: return std::make_unique<plc_io::ConfiguredSpeedBelt>(io.configured_speed_mm_s);
    case EncoderKind::sim: break;
  }
  return std::make_unique<sim::SimBelt>(the_line(line, "encoder"), faults);
}

}  // namespace

FieldDevices::FieldDevices(const FieldIoConfig& io, sim::Line* line, plc_io::Clock& clock,
                           const sim::SimFaults& faults, std::unique_ptr<plc_io::BeltPosition> recorded)
    : reject_(make_reject(io, line, clock, faults)),
      confirm_(make_confirm(io, line, clock, faults)),
      part_sensor_(make_part_sensor(io, line, clock)),
      belt_(make_belt(io, line, clock, faults, std::move(recorded))) {}

plc_io::IoStatus FieldDevices::open() {
  std::vector<plc_io::Device*> devices{reject_.get(), belt_.get()};
  if (confirm_) devices.push_back(confirm_.get());
  if (part_sensor_) devices.push_back(part_sensor_.get());
  for (plc_io::Device* d : devices) {
    const plc_io::IoStatus st = d->open();
    if (!st.ok()) {
      for (plc_io::Device* opened : devices) {
        if (opened == d) break;
        opened->close();
      }
      return plc_io::IoStatus::fail(st.code, d->name() + ": " + st.message);
    }
  }
  open_ = true;
  return plc_io::IoStatus::success();
}

void FieldDevices::close() {
  if (!open_) return;
  reject_->close();  // the output back to its safe level first
  if (confirm_) confirm_->close();
  if (part_sensor_) part_sensor_->close();
  belt_->close();
  open_ = false;
}

}  // namespace cell::app
