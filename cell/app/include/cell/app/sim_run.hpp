#pragma once
// A run of the simulated line through the cell's loop, scored against the simulator's truth.
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "calibration/calibration.hpp"
#include "cell/app/field_io.hpp"
#include "cell/app/sim_report.hpp"
#include "cell/sim/twins.hpp"

namespace cell::app {

// The line, as the commands and the composition root speak of it.
using namespace cell::line;

struct SimRunOptions {
  std::string product = "both";
  int parts = 100;
  double speed_mm_s = 40.0;
  std::vector<sim::SpeedChange> speed_changes;  // the belt's speed profile after the start (tests)
  double defect_rate = 0.25;
  std::uint64_t seed = 1;
  double frame_rate_hz = 0.0;
  double px_per_mm = 3.0;
  int width = 640;
  int height = 480;
  double noise_sigma = 2.0;
  bool motion_blur = false;
  double exposure_us = 100.0;
  double arm_x_mm = 300.0;
  double arm_latency_ms = 15.0;
  bool real_time = false;
  // The CPU the frame loop (detect, inspect, decide) runs on; -1: wherever the scheduler puts it.
  // A thread moved between cores starts on cold caches: pinned, an inspection's time stops
  // depending on where it ran (bench/results/README.md).
  int frame_loop_cpu = -1;
  bool json = false;
  std::string events_path;
  std::string db_path;  // durable event store (SQLite); empty = none
  int modbus_port = -1;                 // serve the PLC map on this port (0: any free); -1: no PLC link
  std::string modbus_bind = "127.0.0.1";
  double linger_s = 0.0;                // keep serving the PLC and the control channel this long after the run
  double plc_watchdog_ms = 0.0;         // safe state when the PLC's heartbeat stops this long; 0: off
  std::string control_path;             // the operator's control socket (`cell recipe switch`); empty: none
  std::string recipes_dir = "recipes/products";  // the recipe library
  std::string can_recipe = "can330";             // recipe run on the cans
  std::string gear_recipe = "gear20";            // recipe run on the gears
  FieldIoConfig field_io;                        // reject output, confirm input, encoder (--io)
  // The cell's calibration (--calibration): its belt frame, lens and reject arm replace the
  // simulated camera's ideal frame and the arm options as far as the cell knows them (the
  // simulated line itself still follows the options). None: the cell knows the line exactly.
  std::optional<calibration::Calibration> calibration;
  sim::SimFaults faults;                         // injected into the twins (tests)
  std::function<void(CellLoop&)> each_cycle;     // called after every cycle (tests observe the loop)
};

struct SimRunResult {
  std::vector<RunTable> tables;  // one per product, in run order
  std::vector<JudgedPart> judged;  // every verdict, joined to the truth
  double elapsed_s = 0.0;        // wall time
};

// Runs each product in turn (cans, then gears, for "both"), product i with seed + i.
SimRunResult run_simulated_line(const SimRunOptions& options, bool show_progress);

// The lowest frame rate (Hz) at which every part of the run's products is seen wholly in view past
// the inspection trigger at least once at the options' belt speed: below it, parts leave
// uninspected (rejected as not_inspected) and some are seen too few times to be judged at all.
double min_whole_view_frame_rate_hz(const SimRunOptions& options);

// Whether this process may run on `cpu` (its affinity mask holds it): what --cpu accepts.
bool may_run_on_cpu(int cpu);

}  // namespace cell::app
