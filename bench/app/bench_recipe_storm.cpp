// How much a PLC toggling "execute recipe change" as fast as it can costs the frame loop: the
// simulated line in real time (gears at 400 mm/s), the frame lag (exposure to the start of
// processing) without any change (the baseline, same run), and with a libmodbus client on loopback
// asking for a change every 10 ms (alternating two recipes), with the changes rate-limited to one
// per 100 ms and unlimited (0: every request prepared, one at a time, off the frame thread).
// Prints JSON; never passes or fails on time.
#include <modbus/modbus.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <thread>

#include <nlohmann/json.hpp>

#include "../../tests/app/short_run.hpp"  // short_run, free_port: the app tests' short simulated run
#include "plc_io/plc_map.hpp"

namespace {

// The storm: set the bit with a recipe number, clear it, every `period`, until told to stop.
void storm(int port, const std::atomic<bool>& stop, std::atomic<int>& asked) {
  modbus_t* ctx = modbus_new_tcp("127.0.0.1", port);
  modbus_set_slave(ctx, 1);
  while (!stop && modbus_connect(ctx) != 0) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  const auto change = static_cast<std::uint16_t>(plc_io::bit(plc_io::ControlBit::execute_recipe_change));
  for (int i = 0; !stop; ++i) {
    modbus_write_register(ctx, plc_io::reg::requested_recipe, static_cast<std::uint16_t>(1 + i % 2));
    modbus_write_register(ctx, plc_io::reg::control, change);
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    modbus_write_register(ctx, plc_io::reg::control, 0);
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    ++asked;
  }
  modbus_close(ctx);
  modbus_free(ctx);
}

nlohmann::json run(bool with_storm, double interval_ms) {
  cell::app::SimRunOptions o = short_run("gear", 60, 7, 0.25);
  o.real_time = true;
  o.modbus_port = free_port();
  o.recipe_change_interval_ms = interval_ms;
  std::atomic<bool> stop{false};
  std::atomic<int> asked{0};
  std::thread plc;
  if (with_storm) plc = std::thread([&] { storm(o.modbus_port, stop, asked); });
  const auto r = cell::app::run_simulated_line(o, false);
  stop = true;
  if (plc.joinable()) plc.join();
  const auto& t = r.tables.at(0);
  return {{"storm", with_storm},
          {"recipe_change_interval_ms", interval_ms},
          {"changes_asked", asked.load()},
          {"recipe_switches", t.counters.recipe_switches},
          {"frames", t.counters.frames},
          {"frame_lag_p50_ms", t.timing.frame_lag.percentile(50)},
          {"frame_lag_p99_ms", t.timing.frame_lag.percentile(99)},
          {"frame_lag_max_ms", t.timing.frame_lag.max()},
          {"frames_late", t.counters.frames_late},
          {"timing_faults", t.counters.timing_faults}};
}

}  // namespace

int main() {
  nlohmann::json out;
  out["baseline"] = run(false, 100.0);
  out["storm_rate_limited"] = run(true, 100.0);
  out["storm_unlimited"] = run(true, 0.0);
  std::printf("%s\n", out.dump(2).c_str());
  return 0;
}
