// The shipped example of a real line's file with an Aravis camera (config/aravis-line.example.yaml)
// is a valid line file, and says what the README says it does.
#include <doctest/doctest.h>

#include "cell/app/line_file.hpp"

using namespace cell;

TEST_CASE("the_aravis_line_example_loads_as_a_line_with_an_aravis_camera") {
  const auto r = app::load_line_file(CELL_SOURCE_DIR "/config/aravis-line.example.yaml");
  REQUIRE_MESSAGE(r.has_value(), (r.has_value() ? std::string() : r.error().message()));
  const app::LineConfig& c = r.value();
  CHECK(c.camera_config.kind == camera::CameraKind::aravis);
  CHECK(c.camera_config.aravis.device_id == "Basler-acA1300-60gm-21234567");
  CHECK(c.camera_config.aravis.pixel_format == "Mono8");
  CHECK(c.camera_config.aravis.timestamp_source == camera::TimestampSource::device);
  CHECK(c.camera_config.aravis.packet_size_bytes == 8192);
  CHECK(c.camera_config.reconnect);
  CHECK(c.width_px == 1280);
  CHECK(c.height_px == 1024);
  CHECK(c.frame_rate_hz == 30.0);
  CHECK(c.frame_timeout_ms == 0.0);  // the watchdog: three frame periods
  CHECK(c.live_camera());
  CHECK(c.wall_clock());
  CHECK(c.active_recipe == "gear20");
  CHECK(c.field_io.reject == app::RejectOutputKind::gpio);
  CHECK(c.field_io.confirm == app::ConfirmInputKind::gpio);
  CHECK(c.field_io.encoder == app::EncoderKind::quadrature);
  CHECK(c.plc);
  CHECK(c.plc_server.port == 502);
  CHECK(c.plc_server.write_allow_list == std::vector<std::string>{"192.0.2.1"});
  CHECK_NOTHROW(camera::validate(c.camera_config));
}
