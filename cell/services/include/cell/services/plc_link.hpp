#pragma once
// The cell's side of the PLC link: publishes the cell's state and results to the Modbus TCP
// server (one consistent snapshot per cycle, never blocking on a client) and acts on the PLC's
// commands (online, reset counters, reject inhibit, recipe change).
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cell/line/cell_loop.hpp"
#include "plc_io/modbus_server.hpp"

namespace cell::services {

// The line's own types, as the services speak of them.
using line::CellLoop;
using line::Counters;
using line::PartEvent;

// Fault codes the cell publishes (input register 8).
constexpr std::uint16_t kFaultPlcWatchdog = 1;  // the PLC's heartbeat stopped
constexpr std::uint16_t kFaultRejectConfirm = 2;  // a reject pulse was not confirmed in its window
constexpr std::uint16_t kFaultRejectOutput = 3;   // the reject output refused a pulse
constexpr std::uint16_t kFaultLoopBehind = 4;     // frames processed later than the bound
constexpr std::uint16_t kFaultFramesLost = 5;     // frames missing where a part could cross unseen
constexpr std::uint16_t kFaultRejectLate = 6;     // a verdict or a pulse after its strike point

class PlcLink {
 public:
  // Loads recipe `number` and hands it to the loop; returns why not when it cannot. It logs the
  // outcome itself (the PLC link does not log it again).
  using RecipeSwitch = std::function<std::optional<std::string>(CellLoop& loop, int number)>;

  PlcLink(plc_io::ModbusServerConfig config, const plc_io::Clock& clock);
  void on_recipe_change(RecipeSwitch f) { switch_recipe_ = std::move(f); }
  // The PLC's belt speed (holding 3-4), for a cell without an encoder: called when it changes.
  using BeltSpeedSink = std::function<void(double speed_mm_s)>;
  void on_belt_speed(BeltSpeedSink f) {
    belt_speed_sink_ = std::move(f);
    plc_belt_speed_.reset();  // a new belt source hears the PLC's speed afresh
  }
  ~PlcLink();

  plc_io::IoStatus start();
  void stop();
  std::uint16_t port() const;

  // Queues a verdict for the PLC's result FIFO (called from the loop's event sink).
  void add_result(const PartEvent& e);
  // Acts on what the PLC asked since the last cycle, then publishes the state. Called once per
  // cycle by the processing thread.
  void cycle(CellLoop& loop, double belt_speed_mm_s, bool running);
  // A run of several products is one cell to the PLC: a finished loop's counters carry over.
  void carry_over(const CellLoop& loop);

 private:
  std::unique_ptr<plc_io::ModbusServer> server_;
  std::vector<plc_io::InspectionResult> pending_;
  bool online_ = false;
  std::uint32_t last_sequence_ = 0;
  Counters carried_;
  RecipeSwitch switch_recipe_;
  BeltSpeedSink belt_speed_sink_;
  std::optional<float> plc_belt_speed_;  // the last value handed to the sink
};

}  // namespace cell::services
