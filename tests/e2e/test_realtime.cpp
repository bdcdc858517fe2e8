// The loop on the wall clock: both products at 40, 400 and 2000 mm/s. Every rejected part is struck
// within the tolerance and nothing else is struck, or, where this machine cannot keep up, the cell
// says so: a timing fault (safe state, counted, on the PLC map) stands beside every miss. Never a
// silent miss, and never a defective part accepted.
//
// CELL_RT_MATRIX=long runs 200 parts of each product, 5 seeds, at every speed (about 45 minutes)
// and prints each table; CELL_RT_HOG=0 leaves out the runs beside a CPU hog. CELL_RT_MATRIX=smoke
// runs one short case (10 cans at 400 mm/s): the ThreadSanitizer stage uses it to run the frame
// loop's threads on the wall clock, where the timing is that of a sanitizer and only the
// "no silent miss" rule holds.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <string>
#include <vector>

#include <doctest/doctest.h>
#include <fmt/format.h>

#include "cell/app/sim_run.hpp"

using cell::app::RunTable;
using cell::app::SimRunOptions;

namespace {

std::string matrix_kind() {
  const char* v = std::getenv("CELL_RT_MATRIX");
  return v != nullptr ? v : "";
}

bool long_matrix() { return matrix_kind() == "long"; }

// A busy process per core at normal priority, competing with the cell until it goes out of scope.
class CpuHog {
 public:
  explicit CpuHog(int processes) {
    for (int i = 0; i < processes; ++i) {
      const pid_t pid = fork();
      if (pid == 0) {
        std::atomic<unsigned long> spin{0};
        for (;;) spin.fetch_add(1, std::memory_order_relaxed);
      }
      if (pid > 0) children_.push_back(pid);
    }
  }
  ~CpuHog() {
    for (const pid_t pid : children_) kill(pid, SIGKILL);
    for (const pid_t pid : children_) waitpid(pid, nullptr, 0);
  }
  CpuHog(const CpuHog&) = delete;
  CpuHog& operator=(const CpuHog&) = delete;
  std::size_t size() const { return children_.size(); }

 private:
  std::vector<pid_t> children_;
};

struct Case {
  std::string product;
  double speed_mm_s;
  int parts;
};

std::vector<Case> matrix() {
  if (long_matrix()) {
    std::vector<Case> m;
    for (const double speed : {40.0, 400.0, 2000.0})
      for (const char* product : {"can", "gear"}) m.push_back({product, speed, 200});
    return m;
  }
  if (matrix_kind() == "smoke") return {{"can", 400.0, 10}};
  // A few seconds of belt each (the arm is 300 mm downstream of the view).
  return {{"gear", 40.0, 2}, {"can", 400.0, 10}, {"gear", 400.0, 10}, {"can", 2000.0, 30}, {"gear", 2000.0, 30}};
}

std::vector<std::uint64_t> seeds() {
  if (long_matrix()) return {1, 2, 3, 4, 5};
  return {1};
}

RunTable run_real_time(const Case& c, std::uint64_t seed) {
  SimRunOptions o;
  o.product = c.product;
  o.parts = c.parts;
  o.speed_mm_s = c.speed_mm_s;
  o.defect_rate = 0.4;
  o.seed = seed;
  o.real_time = true;
  o.recipes_dir = CELL_SOURCE_DIR "/recipes/products";
  const auto r = cell::app::run_simulated_line(o, false);
  REQUIRE(r.tables.size() == 1);
  return r.tables[0];
}

void check_no_silent_miss(const RunTable& t, const std::string& label) {
  INFO(label);
  INFO(fmt::format("strikes {} (wrong {}, outside tolerance {}), rejected not struck {}, never judged {}, "
                   "escapes {}, false rejects {}; timing faults {}, frames dropped {}, late {}, pulses late {}, "
                   "rejects too late {}; frame lag p99 {:.1f} ms, worst strike {:.2f} mm",
                   t.arm->strikes, t.arm->strikes_on_wrong_part, t.arm->strikes_outside_tolerance, t.arm->rejected_not_struck,
                   t.truth->never_judged, t.truth->escapes, t.truth->false_rejects, t.counters.timing_faults, t.counters.frames_dropped,
                   t.counters.frames_late, t.counters.pulses_late, t.counters.rejects_too_late,
                   t.timing.frame_lag.percentile(99), t.arm->error_max_mm));
  CHECK(t.truth->escapes == 0);
  CHECK(t.counters.frames > 0);
  CHECK(t.timing.frame_lag.count() == t.counters.frames);
  CHECK(t.timing.fire_lateness.count() == t.counters.rejects_fired);
  // Struck right, or the cell raised the fault that says why it could not.
  if (!t.all_right()) CHECK(t.counters.timing_faults > 0);
  // A fault with nothing behind it is as wrong as a miss without one.
  if (t.counters.timing_faults > 0)
    CHECK(t.counters.frames_late + t.counters.frames_dropped + t.counters.pulses_late + t.counters.rejects_too_late > 0);
  if (long_matrix()) MESSAGE(label, ": ", t.all_right() ? "all struck right" : "missed, with a timing fault");
}

void run_matrix(const std::string& condition) {
  for (const Case& c : matrix()) {
    for (const std::uint64_t seed : seeds()) {
      const RunTable t = run_real_time(c, seed);
      check_no_silent_miss(t, fmt::format("{}: {} parts of {} at {:g} mm/s, seed {}", condition, c.parts, c.product,
                                          c.speed_mm_s, seed));
    }
  }
}

}  // namespace

TEST_CASE("on the wall clock every rejected part is struck within tolerance, or a timing fault says why") {
  run_matrix("no load");
}

TEST_CASE("beside a busy process on every core, a miss always comes with a timing fault") {
  const char* hog = std::getenv("CELL_RT_HOG");
  if (hog != nullptr && std::string(hog) == "0") return;
  const CpuHog busy(static_cast<int>(sysconf(_SC_NPROCESSORS_ONLN)));
  REQUIRE(busy.size() > 0);
  run_matrix("CPU hog");
}
