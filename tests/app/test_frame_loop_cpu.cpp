// `cell run --cpu N`: the frame loop runs on CPU N for the whole run, and the thread gets its former
// CPUs back afterwards; a CPU the process may not use is refused.
#include <doctest/doctest.h>

#include <pthread.h>
#include <sched.h>

#include <set>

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

TEST_CASE("--cpu accepts only the CPUs this process may run on") {
  const cpu_set_t mine = thread_cpus();
  for (int c = 0; c < 8; ++c) CHECK(cell::app::may_run_on_cpu(c) == static_cast<bool>(CPU_ISSET(c, &mine)));
  CHECK_FALSE(cell::app::may_run_on_cpu(-1));
  CHECK_FALSE(cell::app::may_run_on_cpu(CPU_SETSIZE));
  cell::app::SimRunOptions o = short_run("gear", 2, 3);
  o.frame_loop_cpu = CPU_SETSIZE - 1;
  if (!CPU_ISSET(CPU_SETSIZE - 1, &mine))
    CHECK_THROWS_WITH_AS(cell::app::run_simulated_line(o, false), doctest::Contains("--cpu"), std::runtime_error);
}
