#pragma once
// The cell's field I/O chosen by configuration (the line file's reject_output, confirm_input and
// encoder sections, or `cell run --io FILE` with those alone): the reject output, the reject
// confirmation input and the belt encoder, each a real backend or the simulator's twin, built
// behind their plc_io interfaces so the loop never knows which it drives. Keys, defaults and
// ranges: docs/line.md.
#include <filesystem>
#include <memory>

#include "cell/line/cell_loop.hpp"
#include "cell/sim/twins.hpp"
#include "plc_io/belt_sources.hpp"
#include "plc_io/gpio.hpp"
#include "plc_io/modbus_coil_reject_output.hpp"
#include "plc_io/modbus_edge_input.hpp"
#include "plc_io/reject_defaults.hpp"

namespace cell::app {

// The line, as the commands and the composition root speak of it.
using namespace cell::line;

enum class RejectOutputKind { sim, gpio, modbus_coil, none };  // none: footage, no arm (pulses counted)
enum class ConfirmInputKind { sim, gpio, modbus_input, none };
enum class EncoderKind { sim, quadrature, modbus_counter, configured_speed, recorded };  // recorded: the footage's sidecar
// The part sensor upstream of the view (inspection_on_head: the next part entering). none: no
// sensor; on the simulated line the simulator's truth then stands in for one.
enum class PartSensorKind { none, sim, gpio, modbus_input };

// Plain values; the default is the simulator's twins for everything (what `cell run` uses
// without --io). Only the block of the chosen kind is used.
struct FieldIoConfig {
  RejectOutputKind reject = RejectOutputKind::sim;
  double pulse_ms = plc_io::reject_defaults::pulse_ms;
  plc_io::Energise energise = plc_io::Energise::to_reject;  // gpio, modbus_coil: how the actuator is wired
  plc_io::GpioLineConfig reject_gpio;
  plc_io::ModbusCoilConfig reject_coil;

  ConfirmInputKind confirm = ConfirmInputKind::sim;
  double confirm_window_ms = plc_io::reject_defaults::confirm_window_ms;
  plc_io::GpioLineConfig confirm_gpio;
  plc_io::ModbusEdgeInputConfig confirm_modbus;

  EncoderKind encoder = EncoderKind::sim;
  plc_io::GpioQuadratureConfig quadrature;
  plc_io::ModbusCounterConfig counter;
  double configured_speed_mm_s = 40.0;

  PartSensorKind part_sensor = PartSensorKind::none;
  double part_sensor_upstream_mm = 100.0;  // belt from the sensor to the view's upstream edge at home
  plc_io::GpioLineConfig part_sensor_gpio;
  plc_io::ModbusEdgeInputConfig part_sensor_modbus;
};

// The devices, owned here; the loop borrows them. The simulator's twins act on `line`, which only
// the simulated line has (the line file refuses kind sim for another camera).
class FieldDevices {
 public:
  // `recorded`: the footage's own belt (encoder kind recorded), built by the caller from the camera's
  // sidecar; required for that kind, ignored otherwise.
  FieldDevices(const FieldIoConfig& io, sim::Line* line, plc_io::Clock& clock, const sim::SimFaults& faults,
               std::unique_ptr<plc_io::BeltPosition> recorded = nullptr);
  FieldDevices(const FieldDevices&) = delete;
  FieldDevices& operator=(const FieldDevices&) = delete;
  ~FieldDevices() { close(); }

  // Opens every device; the first that fails is named in the status, and the rest stay closed.
  plc_io::IoStatus open();
  void close();

  plc_io::RejectOutput& reject() { return *reject_; }
  plc_io::BeltPosition& belt() { return *belt_; }
  plc_io::ConfirmInput* confirm() { return confirm_.get(); }  // null: no confirmation
  plc_io::ConfirmInput* part_sensor() { return part_sensor_.get(); }  // an edge input too; null: none
  // The configured-speed belt source (no encoder), whose speed the PLC may set; else null.
  plc_io::ConfiguredSpeedBelt* configured_speed() { return dynamic_cast<plc_io::ConfiguredSpeedBelt*>(belt_.get()); }

 private:
  std::unique_ptr<plc_io::RejectOutput> reject_;
  std::unique_ptr<plc_io::ConfirmInput> confirm_;
  std::unique_ptr<plc_io::ConfirmInput> part_sensor_;
  std::unique_ptr<plc_io::BeltPosition> belt_;
  bool open_ = false;
};

}  // namespace cell::app
