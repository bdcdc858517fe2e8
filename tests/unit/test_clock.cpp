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
