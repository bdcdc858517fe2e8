#pragma once
// A test driver that plays the cell against the Modbus server: a loop every millisecond that takes
// the PLC's commands, judges one part per tick while online (a fixed pseudo-random verdict mix),
// keeps the counters, and publishes. Its counters are "the cell's own table" the clients must match.
#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>
#include <vector>

#include "plc_io/modbus_server.hpp"

namespace test_modbus {

class SimulatedCell {
 public:
  explicit SimulatedCell(plc_io::ModbusServer& server) : server_(server) {
    thread_ = std::thread([this] { run(); });
  }
  ~SimulatedCell() { stop(); }
  void stop() {
    running_ = false;
    if (thread_.joinable()) thread_.join();
  }
  plc_io::CellSnapshot table() const {
    std::lock_guard lock(mutex_);
    return snap_;
  }
  int resets() const { return resets_; }
  std::vector<std::uint16_t> recipe_requests() const {
    std::lock_guard lock(mutex_);
    return recipe_requests_;
  }

 private:
  void judge(std::vector<plc_io::InspectionResult>& out) {
    using plc_io::RejectReason;
    auto& c = snap_.counters;
    rng_ = rng_ * 1103515245u + 12345u;
    const unsigned roll = (rng_ >> 16) % 10;
    plc_io::InspectionResult r;
    r.sequence = ++snap_.sequence;
    r.score = static_cast<float>(roll) / 10.0f;
    r.x_mm = static_cast<float>(r.sequence % 100);
    ++c.total;
    if (roll < 7) {
      r.verdict = plc_io::Verdict::accept;
      ++c.accepts;
    } else {
      r.verdict = plc_io::Verdict::reject;
      ++c.rejects;
      ++c.rejects_fired;
      const RejectReason reasons[] = {RejectReason::no_match, RejectReason::low_score, RejectReason::defect,
                                      RejectReason::size, RejectReason::not_inspected};
      r.reason = reasons[r.sequence % 5];
      std::uint32_t* by_reason[] = {&c.no_match, &c.low_score, &c.defect, &c.size, &c.not_inspected};
      ++*by_reason[r.sequence % 5];
      if (r.sequence % 7 != 0) ++c.rejects_confirmed;
      else ++c.confirm_faults;
    }
    out.push_back(r);
  }

  void run() {
    int recipe_countdown = -1;
    std::uint16_t recipe_target = 0;
    while (running_) {
      const auto cmd = server_.take_commands();
      std::vector<plc_io::InspectionResult> results;
      {
        std::lock_guard lock(mutex_);
        if (cmd.reset_counters) {
          snap_.counters = {};
          ++resets_;
        }
        if (cmd.clear_fault) snap_.faults = {};
        if (cmd.recipe_change) {
          recipe_target = *cmd.recipe_change;
          recipe_requests_.push_back(recipe_target);
          recipe_countdown = 20;  // a recipe change takes ~20 ms
        }
        snap_.ready = true;
        snap_.online = cmd.online_request;
        snap_.busy = recipe_countdown >= 0;
        snap_.reject_armed = snap_.online && !cmd.reject_inhibit;
        if (snap_.online && recipe_countdown < 0) judge(results);
        if (recipe_countdown == 0) {
          const bool ok = recipe_target >= 1 && recipe_target <= 99;
          if (ok) snap_.active_recipe = recipe_target;
          server_.report_recipe_change(ok);
        }
        if (recipe_countdown >= 0) --recipe_countdown;
        server_.publish(snap_, results);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }

  plc_io::ModbusServer& server_;
  mutable std::mutex mutex_;
  plc_io::CellSnapshot snap_;
  std::vector<std::uint16_t> recipe_requests_;
  std::atomic<int> resets_{0};
  unsigned rng_ = 1;
  std::atomic<bool> running_{true};
  std::thread thread_;
};

}  // namespace test_modbus
