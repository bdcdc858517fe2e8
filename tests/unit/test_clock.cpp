#include <doctest/doctest.h>

#include "plc_io/clock.hpp"

TEST_CASE("virtual clock jumps forward on sleep and never goes back") {
  plc_io::VirtualClock clock;
  CHECK(clock.now() == 0);
  clock.sleep_until(plc_io::ns_from_ms(5));
  CHECK(clock.now() == 5'000'000);
  clock.sleep_until(plc_io::ns_from_ms(2));
  CHECK(clock.now() == 5'000'000);
}

TEST_CASE("steady clock absolute sleep returns at or after the deadline") {
  plc_io::SteadyClock clock;
  const auto deadline = clock.now() + plc_io::ns_from_ms(2);
  clock.sleep_until(deadline);
  CHECK(clock.now() >= deadline);
}

TEST_CASE("a spinning sleep returns at or after its deadline, on either clock, also for a deadline that has passed") {
  plc_io::SteadyClock steady;
  for (const plc_io::TimeNs ahead : {plc_io::ns_from_ms(3), plc_io::ns_from_ms(0.1), plc_io::TimeNs{0}, -plc_io::ns_from_ms(1)}) {
    CAPTURE(ahead);
    const auto deadline = steady.now() + ahead;
    steady.sleep_until_spinning(deadline, 200'000);
    CHECK(steady.now() >= deadline);
  }
  plc_io::VirtualClock virtual_clock;  // spins nothing: virtual time jumps to the deadline
  virtual_clock.sleep_until_spinning(plc_io::ns_from_ms(7), 200'000);
  CHECK(virtual_clock.now() == plc_io::ns_from_ms(7));
}
