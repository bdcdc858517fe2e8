// Hardware acceptance for the libgpiod backends. Runs where a GPIO chip exists (gpio-sim or real):
// CELL_GPIO_CHIP (default: the first /dev/gpiochip*) and CELL_GPIO_OUT_LINE (default 0) name a
// free line that may be pulsed. Without a chip it prints that it skipped and exits 77 (ctest
// SKIP_RETURN_CODE): it checked nothing, and a failure is never taken for a skip.
#define DOCTEST_CONFIG_IMPLEMENT
#include <doctest/doctest.h>

#include <cstdio>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "plc_io/gpio.hpp"

using namespace plc_io;

namespace {
std::string first_chip() {
  if (const char* env = std::getenv("CELL_GPIO_CHIP")) return env;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator("/dev", ec))
    if (e.path().filename().string().rfind("gpiochip", 0) == 0) return e.path().string();
  return "";
}
}  // namespace

TEST_CASE("GPIO reject output pulses a real line, wired either way") {
  const auto chip = first_chip();
  SteadyClock clock;
  GpioLineConfig c;
  c.chip = chip;
  const char* line = std::getenv("CELL_GPIO_OUT_LINE");
  c.line = line ? static_cast<unsigned>(std::atoi(line)) : 0u;
  for (const Energise e : {Energise::to_reject, Energise::to_pass}) {
    GpioRejectOutput out(c, clock, e);
    const auto st = out.open();
    REQUIRE_MESSAGE(st.ok(), st.message);
    CHECK(out.pulse(clock.now(), ns_from_ms(5)).ok());
    out.close();
  }
  GpioLineConfig bad = c;
  bad.line = 100000;
  GpioRejectOutput beyond(bad, clock);
  CHECK(beyond.open().code == IoCode::config);
}

int main(int argc, char** argv) {
  if (first_chip().empty()) {
    std::puts("SKIPPED: no GPIO chip on this machine (/dev/gpiochip* absent, CELL_GPIO_CHIP unset): "
              "the libgpiod hardware test did not run");
    return 77;
  }
  doctest::Context context(argc, argv);
  return context.run();
}
