// Field I/O chosen by configuration (`cell run --io FILE`): the file is validated once (errors
// name the file, key and line), and the devices it names are the ones the running cell drives.
// A Modbus coil on a libmodbus peer on loopback gets one pulse per rejected part of a short
// simulated run; a GPIO chip that cannot be opened stops the run naming it (the GPIO backend itself
// is test_plc_io_gpio_hw's, a skip where no chip exists). Nothing here skips.
#include <doctest/doctest.h>

#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

#include "../plc_io/modbus_peer.hpp"
#include "cell/app/field_io.hpp"
#include "short_run.hpp"

using cell::app::FieldIoConfig;
using cell::app::load_field_io;
namespace fs = std::filesystem;

namespace {

// A config file in the test's own temporary folder.
fs::path write_config(const std::string& name, const std::string& text) {
  const fs::path dir = fs::temp_directory_path() / ("cell-field-io-test-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path file = dir / name;
  std::ofstream(file) << text;
  return file;
}

// The loader's message, or "" when it loaded (doctest evaluates the message either way).
std::string why_refused(const safe_input::Expected<FieldIoConfig, safe_input::InputError>& r) {
  return r.has_value() ? std::string() : r.error().message();
}

// The error's message for a config that must be refused.
std::string refusal(const std::string& text) {
  const fs::path file = write_config("bad.yaml", text);
  const auto r = load_field_io(file);
  REQUIRE_FALSE(r.has_value());
  const std::string m = r.error().message();
  CHECK(m.find(file.string()) == 0);
  return m;
}

cell::app::SimRunOptions short_gear_run(const FieldIoConfig& io) {
  cell::app::SimRunOptions o = short_run("gear", 16, 31);
  o.field_io = io;
  return o;
}

}  // namespace

TEST_CASE("the shipped example loads into the backends it names") {
  const auto r = load_field_io(CELL_SOURCE_DIR "/config/field-io.example.yaml");
  REQUIRE_MESSAGE(r.has_value(), why_refused(r));
  const FieldIoConfig& c = r.value();
  CHECK(c.reject == cell::app::RejectOutputKind::modbus_coil);
  CHECK(c.reject_coil.link.port == 502);
  CHECK(c.pulse_ms == 30.0);
  CHECK(c.confirm == cell::app::ConfirmInputKind::modbus_input);
  CHECK(c.confirm_window_ms == 150.0);
  CHECK(c.encoder == cell::app::EncoderKind::modbus_counter);
  CHECK(c.counter.address == 10);
  CHECK(c.counter.mm_per_count == 0.05);
}

TEST_CASE("a section left out is the simulator's twin; an empty file is all twins") {
  const auto r = load_field_io(write_config("partial.yaml", "confirm_input:\n  kind: none\n"));
  REQUIRE_MESSAGE(r.has_value(), why_refused(r));
  CHECK(r.value().reject == cell::app::RejectOutputKind::sim);
  CHECK(r.value().confirm == cell::app::ConfirmInputKind::none);
  CHECK(r.value().encoder == cell::app::EncoderKind::sim);
}

TEST_CASE("a bad config is refused with the file, the key and its line") {
  CHECK(refusal("reject_output:\n  kind: modbus_coil\n  port: 70000\n").find(":3: reject_output.port: expected an integer in [1, 65535], got '70000'") !=
        std::string::npos);
  CHECK(refusal("reject_output:\n  kind: relay\n").find(":2: reject_output.kind: expected one of sim, gpio, modbus_coil") !=
        std::string::npos);
  CHECK(refusal("encoder:\n  speed_mm_s: 40\n").find("encoder.kind: expected one of") != std::string::npos);
  CHECK(refusal("confirm_input:\n  kind: none\n  window_ms: 100\n").find(":3: confirm_input.window_ms: expected a key of confirm_input kind none") !=
        std::string::npos);
  CHECK(refusal("encoder:\n  kind: modbus_counter\n  bits: 24\n").find(":3: encoder.bits: expected 16 or 32") != std::string::npos);
  CHECK(refusal("encoder:\n  kind: configured_speed\n  speed_mm_s: fast\n").find("encoder.speed_mm_s: expected a number") !=
        std::string::npos);
  CHECK(refusal("plc:\n  port: 502\n").find("plc: expected one of the sections") != std::string::npos);
  CHECK(refusal("reject_output: gpio\n").find("reject_output: expected a mapping") != std::string::npos);
}

TEST_CASE("GPIO configuration errors are refused at load, naming the key") {
  CHECK(refusal("reject_output:\n  kind: gpio\n  chip: gpiochip0\n  line: -1\n").find(":4: reject_output.line: expected an integer") !=
        std::string::npos);
  CHECK(refusal("reject_output:\n  kind: gpio\n  active_low: maybe\n").find("reject_output.active_low: expected true or false") !=
        std::string::npos);
  CHECK(refusal("reject_output:\n  kind: gpio\n  host: 10.0.0.5\n").find("reject_output.host: expected a key of reject_output kind gpio") !=
        std::string::npos);
  CHECK(refusal("encoder:\n  kind: quadrature\n  line_a: 4\n  line_b: 4\n").find(":4: encoder.line_b: expected a line other than line_a") !=
        std::string::npos);
  CHECK(refusal("confirm_input:\n  kind: gpio\n  chip: ''\n").find("confirm_input.chip: expected a string of 1 to 64 characters") != std::string::npos);
}

TEST_CASE("a GPIO reject output whose chip cannot be opened stops the run naming it") {
  // A path that exists on no machine: the refusal is checked everywhere, gpiochip or not (the GPIO
  // backend itself is exercised by test_plc_io_gpio_hw where a chip exists).
  const std::string chip = (write_config("gpio.yaml", "").parent_path() / "no-such-gpiochip").string();
  const auto r = load_field_io(write_config("gpio.yaml", "reject_output:\n  kind: gpio\n  chip: " + chip + "\n  line: 17\n"));
  REQUIRE_MESSAGE(r.has_value(), why_refused(r));
  try {
    (void)cell::app::run_simulated_line(short_gear_run(r.value()), false);
    FAIL("the run started without its reject output");
  } catch (const std::runtime_error& e) {
    CHECK(std::string(e.what()).find(chip) != std::string::npos);
  }
}

TEST_CASE("a modbus_coil reject output on a loopback peer gets one pulse per rejected part") {
  plc_io::SteadyClock peer_clock;
  test_modbus::ModbusPeer peer(peer_clock);
  const auto r = load_field_io(write_config(
      "coil.yaml", "reject_output:\n  kind: modbus_coil\n  host: 127.0.0.1\n  port: " + std::to_string(peer.port()) +
                       "\n  unit: 1\n  address: 5\n  pulse_ms: 12\n  response_timeout_ms: 500\n"
                       "confirm_input:\n  kind: none\n"));
  REQUIRE_MESSAGE(r.has_value(), why_refused(r));
  const auto run = cell::app::run_simulated_line(short_gear_run(r.value()), false);
  REQUIRE(run.tables.size() == 1);
  const auto& c = run.tables[0].counters;
  REQUIRE(c.rejected > 0);
  CHECK(c.accepted > 0);
  CHECK(c.rejects_fired == c.rejected);
  CHECK(c.reject_output_faults == 0);
  CHECK(c.rejects_unconfirmed == 0);  // no confirm input: nothing expected
  const auto writes = peer.writes();
  std::size_t on = 0, off = 0;
  for (const auto& w : writes) {
    CHECK(w.coil == 5);
    (w.on ? on : off) += 1;
  }
  CHECK(on == c.rejected);
  CHECK(off == on + 2);  // each pulse ends inactive; plus the safe level at open and at close
  CHECK(run.tables[0].arm->strikes == 0);  // the simulated arm was not the output
}

TEST_CASE("a modbus_coil wired to energise to pass is held energised while the cell runs, dropped for each reject, and left de-energised") {
  plc_io::SteadyClock peer_clock;
  test_modbus::ModbusPeer peer(peer_clock);
  const auto r = load_field_io(write_config(
      "coil-pass.yaml", "reject_output:\n  kind: modbus_coil\n  energise_to: pass\n  host: 127.0.0.1\n  port: " +
                            std::to_string(peer.port()) +
                            "\n  unit: 1\n  address: 5\n  pulse_ms: 12\n  response_timeout_ms: 500\n"
                            "confirm_input:\n  kind: none\n"));
  REQUIRE_MESSAGE(r.has_value(), why_refused(r));
  CHECK(r.value().energise == plc_io::Energise::to_pass);
  const auto run = cell::app::run_simulated_line(short_gear_run(r.value()), false);
  REQUIRE(run.tables.size() == 1);
  const auto& c = run.tables[0].counters;
  REQUIRE(c.rejected > 0);
  CHECK(c.rejects_fired == c.rejected);
  const auto writes = peer.writes();
  REQUIRE(writes.size() == 2 * c.rejected + 2);
  CHECK(writes.front().on);   // open: energised, the gate held open for good parts
  CHECK_FALSE(writes.back().on);  // close: de-energised, the safe level (every part rejected)
  for (std::size_t i = 1; i + 1 < writes.size(); i += 2) {
    CHECK_FALSE(writes[i].on);  // a reject drops the gate
    CHECK(writes[i + 1].on);    // and it is held open again after the pulse
  }
}

TEST_CASE("energise_to is a choice of reject or pass, for the gpio and modbus_coil outputs only") {
  CHECK(refusal("reject_output:\n  kind: gpio\n  energise_to: maybe\n").find("reject_output.energise_to") != std::string::npos);
  CHECK(refusal("reject_output:\n  kind: sim\n  energise_to: pass\n").find("reject_output.energise_to") != std::string::npos);
  const auto r = load_field_io(write_config("gpio-pass.yaml", "reject_output:\n  kind: gpio\n  energise_to: pass\n"));
  REQUIRE_MESSAGE(r.has_value(), why_refused(r));
  CHECK(r.value().energise == plc_io::Energise::to_pass);
  const auto d = load_field_io(write_config("gpio-default.yaml", "reject_output:\n  kind: gpio\n"));
  REQUIRE_MESSAGE(d.has_value(), why_refused(d));
  CHECK(d.value().energise == plc_io::Energise::to_reject);
}
