#pragma once
// The cell's side of the PLC link: publishes the cell's state and results to the Modbus TCP
// server (one consistent snapshot per cycle, never blocking on a client) and acts on the PLC's
// commands (online, reset counters, reject inhibit, recipe change).
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "cell/line/cell_loop.hpp"
#include "cell/line/head_follow.hpp"
#include "plc_io/modbus_server.hpp"

namespace cell::services {

// The line's own types, as the services speak of them.
using line::CellLoop;
using line::Counters;
using line::PartEvent;

// Fault codes the cell publishes (input register 8): plc_io::FaultCode is their one list.
constexpr auto kFaultPlcWatchdog = static_cast<std::uint16_t>(plc_io::FaultCode::plc_watchdog);
constexpr auto kFaultRejectConfirm = static_cast<std::uint16_t>(plc_io::FaultCode::reject_confirm);
constexpr auto kFaultRejectOutput = static_cast<std::uint16_t>(plc_io::FaultCode::reject_output);
constexpr auto kFaultRecord = static_cast<std::uint16_t>(plc_io::FaultCode::record);
constexpr auto kFaultPartLost = static_cast<std::uint16_t>(plc_io::FaultCode::part_lost);

class PlcLink {
 public:
  // The PLC's recipe change, in two halves so the frame thread never waits for a recipe to load:
  // `request` takes the PLC's number (it must not block: the recipe is prepared elsewhere), and
  // `apply`, called every cycle on the frame thread, swaps in a recipe once it is prepared and
  // returns whether it switched (nothing while none is ready). Both log their own outcome.
  using RecipeRequest = std::function<void(int number)>;
  using RecipeApply = std::function<std::optional<bool>(CellLoop& loop)>;

  PlcLink(plc_io::ModbusServerConfig config, const plc_io::Clock& clock);
  void on_recipe_change(RecipeRequest request, RecipeApply apply) {
    request_recipe_ = std::move(request);
    apply_recipe_ = std::move(apply);
  }
  // The PLC's belt speed (holding 3-4), for a cell without an encoder: called when it changes.
  using BeltSpeedSink = std::function<void(double speed_mm_s)>;
  void on_belt_speed(BeltSpeedSink f) {
    belt_speed_sink_ = std::move(f);
    plc_belt_speed_.reset();  // a new belt source hears the PLC's speed afresh
  }
  // The PLC's reset bit zeroes the loop's counters and then calls this (the records' counters);
  // its clear-fault bit clears the loop's latched faults and then calls this.
  void on_reset_counters(std::function<void()> f) { reset_counters_ = std::move(f); }
  void on_clear_fault(std::function<void()> f) { clear_fault_ = std::move(f); }
  // The record fault (fault code 8), as the records report it; published at the next cycle.
  void set_record_fault(bool active, std::uint32_t occurrences);
  // The pan/tilt head (fault code 9 while it does not answer), as the follower sees it; published
  // at the next cycle.
  void set_head(const line::HeadSnapshot& head);
  ~PlcLink();

  plc_io::IoStatus start();
  void stop();
  std::uint16_t port() const;

  // Queues a verdict for the PLC's result FIFO, published at the next cycle. From any thread (the
  // records' writer, once the verdict is durable).
  void add_result(const PartEvent& e);
  // Acts on what the PLC asked since the last cycle, then publishes the state. Called once per
  // cycle by the processing thread.
  void cycle(CellLoop& loop, double belt_speed_mm_s, bool running);
  // A run of several products is one cell to the PLC: a finished loop's counters carry over.
  void carry_over(const CellLoop& loop);
  // Zeroes the counters the PLC sees (the loop's, and those carried over): the PLC's reset bit and
  // the HMI's reset take this one path. On the processing thread.
  void reset_counters(CellLoop& loop);
  // The counters the PLC sees: those carried over plus the running loop's.
  Counters counters(const CellLoop& loop) const;

  // The link as the HMI shows it; read on the processing thread, like cycle().
  struct LinkState {
    bool online = false;            // the PLC holds the cell online (control bit 0)
    bool watchdog_expired = false;  // the PLC's heartbeat stopped
    std::uint64_t connections = 0;  // open Modbus TCP connections
  };
  LinkState state() const;
  // The fault table and the head as the last cycle published them (the watchdog's fault active
  // while it is expired); read on the processing thread, like cycle().
  const plc_io::FaultTable& faults() const { return published_faults_; }
  const plc_io::HeadPublished& head() const { return published_head_; }

 private:
  std::unique_ptr<plc_io::ModbusServer> server_;
  std::mutex results_mutex_;
  std::vector<plc_io::InspectionResult> pending_;  // guarded by results_mutex_
  std::uint32_t last_sequence_ = 0;                // guarded by results_mutex_
  bool record_fault_ = false;                      // guarded by results_mutex_
  std::uint32_t record_faults_ = 0;                // guarded by results_mutex_
  line::HeadSnapshot head_;                        // guarded by results_mutex_
  plc_io::FaultTable published_faults_;
  plc_io::HeadPublished published_head_;
  bool online_ = false;
  bool watchdog_expired_ = false;
  Counters carried_;
  RecipeRequest request_recipe_;
  RecipeApply apply_recipe_;
  BeltSpeedSink belt_speed_sink_;
  std::function<void()> reset_counters_, clear_fault_;
  std::optional<float> plc_belt_speed_;  // the last value handed to the sink
};

}  // namespace cell::services
