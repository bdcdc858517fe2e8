// A cell without an encoder works with a configured belt speed; the PLC may tell it the real one
// (holding 3-4, f32), and the cell then aims its rejects by it and publishes the speed it uses
// (input 54-55). The PLC here is libmodbus's client on loopback.
#include <doctest/doctest.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>

#include "short_run.hpp"
#include "plc_io/plc_map.hpp"
#include "plc_io/register_words.hpp"

namespace reg = plc_io::reg;

namespace {

// A run whose cell believes the belt runs at half its real 400 mm/s until the PLC (if
// `plc_tells`) writes the real speed at its first poll. Returns the run and the published speeds.
struct Outcome {
  cell::app::RunResult run;
  float published_first = -1.0f, published_last = -1.0f;
};

Outcome run_with_configured_speed(bool plc_tells) {
  cell::app::SimRunOptions o = short_run("gear", 16, 31);
  o.field_io.encoder = cell::app::EncoderKind::configured_speed;
  o.field_io.configured_speed_mm_s = 200.0;
  o.modbus_port = free_port();
  modbus_t* ctx = modbus_new_tcp("127.0.0.1", o.modbus_port);
  modbus_set_slave(ctx, 1);
  modbus_set_response_timeout(ctx, 1, 0);
  bool connected = false;
  Outcome out;
  o.each_cycle = [&](cell::line::CellLoop&) {
    if (!connected) {
      connected = modbus_connect(ctx) == 0;
      if (!connected) return;
      if (plc_tells) {
        std::array<std::uint16_t, 2> w{};
        plc_io::put_f32(w, 400.0f, plc_io::WordOrder::high_first);
        REQUIRE(modbus_write_registers(ctx, reg::plc_belt_speed_mm_s, 2, w.data()) == 2);
      }
    }
    std::array<std::uint16_t, 2> r{};
    REQUIRE(modbus_read_input_registers(ctx, reg::belt_speed_mm_s, 2, r.data()) == 2);
    const float v = plc_io::get_f32(r, plc_io::WordOrder::high_first);
    if (out.published_first < 0) out.published_first = v;
    out.published_last = v;
  };
  out.run = cell::app::run_simulated_line(o, false);
  modbus_close(ctx);
  modbus_free(ctx);
  REQUIRE(connected);
  return out;
}

}  // namespace

TEST_CASE("the PLC's belt speed is what a cell without an encoder aims by, and what it publishes") {
  const Outcome told = run_with_configured_speed(true);
  REQUIRE(told.run.tables.size() == 1);
  const auto& t = told.run.tables[0];
  CHECK(told.published_last == doctest::Approx(400.0f));
  CHECK(t.counters.rejected > 0);
  CHECK(t.arm->strikes_on_rejected_part == t.counters.rejected);
  CHECK(t.arm->error_max_mm < 1.0);

  // Not told, the cell aims by its configured 200 mm/s, publishes that, and misses.
  const Outcome untold = run_with_configured_speed(false);
  const auto& u = untold.run.tables[0];
  CHECK(untold.published_last == doctest::Approx(200.0f));
  CHECK(u.arm->strikes_on_rejected_part < u.counters.rejected);
}
