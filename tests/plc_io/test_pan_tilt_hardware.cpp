// Hardware acceptance for the pan/tilt drivers, where a real head is wired and named:
//   CELL_PELCO_DEVICE (and CELL_PELCO_ADDRESS, CELL_PELCO_BAUD): a Pelco-D head on a serial port;
//   CELL_MAESTRO_DEVICE: a Maestro servo controller's command port (servos on channels 0 and 1);
//   CELL_PWM_CHIP: a /sys/class/pwm/pwmchipN with servos on channels 0 and 1.
// Each moves its head 5 degrees off its park pose and back and reads the pose. With none named
// it prints that it skipped and exits 77 (ctest SKIP_RETURN_CODE): it checked nothing.
#define DOCTEST_CONFIG_IMPLEMENT
#include <doctest/doctest.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>

#include "plc_io/pan_tilt_maestro.hpp"
#include "plc_io/pan_tilt_pelco_d.hpp"
#include "plc_io/pan_tilt_pwm.hpp"

using namespace plc_io;

namespace {

const char* env(const char* name) {
  const char* v = std::getenv(name);
  return v != nullptr && *v != '\0' ? v : nullptr;
}

// Off the park pose and back; the head answers and ends where it started.
void nudge(PanTiltHead& head) {
  SteadyClock clock;
  const auto opened = head.open();
  REQUIRE_MESSAGE(opened.ok(), opened.message);
  PanTiltPose start;
  REQUIRE(head.pose(clock.now(), start).ok());
  const PanTiltPose off = head.limits().clamp({start.pan_deg + 5.0, start.tilt_deg});
  REQUIRE(head.command(clock.now(), {off, 20.0, 20.0}).ok());
  std::this_thread::sleep_for(std::chrono::seconds(1));
  PanTiltPose p;
  REQUIRE(head.pose(clock.now(), p).ok());
  CHECK(std::abs(p.pan_deg - off.pan_deg) < 1.0);
  REQUIRE(head.command(clock.now(), {start, 20.0, 20.0}).ok());
  std::this_thread::sleep_for(std::chrono::seconds(1));
  REQUIRE(head.pose(clock.now(), p).ok());
  CHECK(std::abs(p.pan_deg - start.pan_deg) < 1.0);
  head.close();
}

}  // namespace

TEST_CASE("a real Pelco-D head moves and reports its pose (CELL_PELCO_DEVICE)") {
  const char* dev = env("CELL_PELCO_DEVICE");
  if (dev == nullptr) return;
  PelcoDConfig c;
  c.device = dev;
  if (const char* a = env("CELL_PELCO_ADDRESS")) c.address = std::atoi(a);
  if (const char* b = env("CELL_PELCO_BAUD")) c.baud = std::atoi(b);
  c.limits.max_speed_deg_s = c.positioning_speed_deg_s;
  PelcoDHead head(c);
  nudge(head);
}

TEST_CASE("a real Maestro moves two servos and reports their pulses (CELL_MAESTRO_DEVICE)") {
  const char* dev = env("CELL_MAESTRO_DEVICE");
  if (dev == nullptr) return;
  MaestroConfig c;
  c.device = dev;
  MaestroHead head(c);
  nudge(head);
}

TEST_CASE("real PWM channels drive two servos (CELL_PWM_CHIP)") {
  const char* chip = env("CELL_PWM_CHIP");
  if (chip == nullptr) return;
  PwmServoConfig c;
  c.chip = chip;
  PwmServoHead head(c);
  nudge(head);
}

int main(int argc, char** argv) {
  if (!env("CELL_PELCO_DEVICE") && !env("CELL_MAESTRO_DEVICE") && !env("CELL_PWM_CHIP")) {
    std::puts("SKIPPED: no pan/tilt head on this machine (CELL_PELCO_DEVICE, CELL_MAESTRO_DEVICE, "
              "CELL_PWM_CHIP unset): the pan/tilt hardware test did not run");
    return 77;
  }
  doctest::Context context(argc, argv);
  return context.run();
}
