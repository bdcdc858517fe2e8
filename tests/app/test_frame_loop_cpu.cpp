// `cell run --cpu N`: the frame loop runs on CPU N for the whole run, and the thread gets its former
// CPUs back afterwards; a CPU the process may not use is refused. `--realtime-priority N`: the frame
// loop runs at SCHED_FIFO N where the system allows it, and the run stops with the reason where not.
#include <doctest/doctest.h>

#include <pthread.h>
#include <sched.h>

#include <set>
#include <thread>
#include <vector>

#include "cell/app/composition.hpp"
#include "short_run.hpp"

namespace {

cpu_set_t thread_cpus() {
  cpu_set_t s;
  CPU_ZERO(&s);
  pthread_getaffinity_np(pthread_self(), sizeof(s), &s);
  return s;
}

}  // namespace

TEST_CASE("the frame loop runs on the CPU --cpu names, then the thread is unpinned again") {
  const cpu_set_t before = thread_cpus();
  int last = -1;
  for (int c = 0; c < CPU_SETSIZE; ++c)
    if (CPU_ISSET(c, &before)) last = c;
  REQUIRE(last >= 0);
  cell::app::SimRunOptions o = short_run("gear", 4, 3);
  o.frame_loop_cpu = last;
  std::set<int> seen;
  bool pinned_throughout = true;
  o.each_cycle = [&](cell::line::CellLoop&) {
    seen.insert(sched_getcpu());
    const cpu_set_t now = thread_cpus();
    pinned_throughout = pinned_throughout && CPU_COUNT(&now) == 1 && CPU_ISSET(last, &now);
  };
  const auto r = cell::app::run_simulated_line(o, false);
  REQUIRE(r.tables.size() == 1);
  CHECK(r.tables[0].truth->parts_on_belt == 4);
  CHECK(r.tables[0].counters.parts == 4);
  CHECK(pinned_throughout);
  CHECK(seen == std::set<int>{last});
  const cpu_set_t after = thread_cpus();
  CHECK(CPU_EQUAL(&before, &after));
}

// Restricts the calling thread to `cpus` while it lives (what the process "may run on" is the
// calling thread's affinity mask), then restores it.
class RestrictedTo {
 public:
  explicit RestrictedTo(const cpu_set_t& cpus) : before_(thread_cpus()) {
    REQUIRE(pthread_setaffinity_np(pthread_self(), sizeof(cpus), &cpus) == 0);
  }
  ~RestrictedTo() { pthread_setaffinity_np(pthread_self(), sizeof(before_), &before_); }
  RestrictedTo(const RestrictedTo&) = delete;
  RestrictedTo& operator=(const RestrictedTo&) = delete;

 private:
  cpu_set_t before_;
};

TEST_CASE("--cpu refuses a CPU outside the process's affinity before the line starts, and runs on one inside it") {
  const cpu_set_t mine = thread_cpus();
  std::vector<int> cpus;
  for (int c = 0; c < CPU_SETSIZE; ++c)
    if (CPU_ISSET(c, &mine)) cpus.push_back(c);
  REQUIRE(!cpus.empty());
  // Only the first CPU allowed: every other one, and one past the mask's end, is refused.
  cpu_set_t only_first;
  CPU_ZERO(&only_first);
  CPU_SET(cpus.front(), &only_first);
  const RestrictedTo restricted(only_first);
  std::vector<int> refused{CPU_SETSIZE - 1, CPU_SETSIZE};
  if (cpus.size() > 1) refused.push_back(cpus[1]);
  for (const int c : refused) {
    INFO("cpu ", c);
    cell::app::SimRunOptions o = short_run("gear", 2, 3);
    o.frame_loop_cpu = c;
    int cycles = 0;
    o.each_cycle = [&](cell::line::CellLoop&) { ++cycles; };
    CHECK_THROWS_WITH_AS(cell::app::run_simulated_line(o, false), doctest::Contains("--cpu"), std::runtime_error);
    CHECK(cycles == 0);  // refused before the line ran a single frame
  }
  cell::app::SimRunOptions o = short_run("gear", 2, 3);
  o.frame_loop_cpu = cpus.front();
  std::set<int> seen;
  o.each_cycle = [&](cell::line::CellLoop&) { seen.insert(sched_getcpu()); };
  const auto r = cell::app::run_simulated_line(o, false);
  REQUIRE(r.tables.size() == 1);
  CHECK(r.tables[0].counters.parts == 2);
  CHECK(seen == std::set<int>{cpus.front()});
}

// Whether this process may give a thread SCHED_FIFO (CAP_SYS_NICE or an rtprio limit), tried on a
// thread of its own.
bool may_use_fifo(int priority) {
  bool granted = false;
  std::thread probe([&] {
    sched_param sp{};
    sp.sched_priority = priority;
    granted = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
  });
  probe.join();
  return granted;
}

TEST_CASE("loop.realtime_priority: the frame loop runs at SCHED_FIFO in real time, or the run stops with the reason first") {
  cell::app::LineConfig c = cell::app::to_line_config(short_run("gear", 2, 3));
  c.clock = cell::app::ClockKind::wall;
  c.realtime_priority = 20;
  int policy_before = -1;
  sched_param before{};
  REQUIRE(pthread_getschedparam(pthread_self(), &policy_before, &before) == 0);
  int cycles = 0, fifo_cycles = 0;
  cell::app::RunHooks hooks;
  hooks.each_cycle = [&](cell::line::CellLoop&) {
    int policy = -1;
    sched_param sp{};
    pthread_getschedparam(pthread_self(), &policy, &sp);
    ++cycles;
    fifo_cycles += policy == SCHED_FIFO && sp.sched_priority == 20;
  };
  if (may_use_fifo(20)) {
    const auto r = cell::app::run_line(c, hooks);
    REQUIRE(r.tables.size() == 1);
    CHECK(r.tables[0].counters.parts == 2);
    CHECK(cycles > 0);
    CHECK(fifo_cycles == cycles);
  } else {
    MESSAGE("SCHED_FIFO is not allowed here: checking that the run refuses before its first frame");
    CHECK_THROWS_WITH_AS(cell::app::run_line(c, hooks), doctest::Contains("loop.realtime_priority 20"), std::runtime_error);
    CHECK(cycles == 0);
  }
  // The calling thread has its own policy back.
  int policy_after = -1;
  sched_param after{};
  REQUIRE(pthread_getschedparam(pthread_self(), &policy_after, &after) == 0);
  CHECK(policy_after == policy_before);
  CHECK(after.sched_priority == before.sched_priority);
}
