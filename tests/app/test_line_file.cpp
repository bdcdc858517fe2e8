// The line file (docs/line.md): the docs' key table is the loader's own; a file of every camera and
// device kind validates; each malformed file gets its own clear error naming the file, the key and
// its line; `cell line check` prints a configuration that reads back to the same; `cell run`'s
// --modbus-writes and --modbus-allow set who may write as plc.writes and plc.allow do.
#include <doctest/doctest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "cell/app/composition.hpp"
#include "cell/app/line_file.hpp"
#include "support/command.hpp"

namespace fs = std::filesystem;
using cell::app::load_line_file;

namespace {

class TempDir {
 public:
  TempDir() {
    std::string t = (fs::temp_directory_path() / "cell-line-XXXXXX").string();
    REQUIRE(mkdtemp(t.data()) != nullptr);
    path_ = t;
  }
  ~TempDir() { fs::remove_all(path_); }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

fs::path write(const fs::path& dir, const std::string& name, const std::string& text) {
  const fs::path p = dir / name;
  std::ofstream(p) << text;
  return p;
}

// A non-sim camera's devices and recipe, for files that test one other section.
const std::string kFileCamera =
    "camera:\n  kind: file\n  path: footage\n"
    "recipes:\n  library: " CELL_SOURCE_DIR "/recipes/products\n  active: gear20\n"
    "reject_output:\n  kind: none\n"
    "confirm_input:\n  kind: none\n"
    "encoder:\n  kind: configured_speed\n  speed_mm_s: 100\n";

}  // namespace

TEST_CASE("docs/line.md lists exactly the loader's keys") {
  std::ifstream in(CELL_SOURCE_DIR "/docs/line.md");
  REQUIRE(in.good());
  std::ostringstream s;
  s << in.rdbuf();
  const std::string doc = s.str();
  const std::string begin = "<!-- BEGIN GENERATED: cell line schema -->\n", end = "<!-- END GENERATED -->";
  const auto b = doc.find(begin), e = doc.find(end);
  REQUIRE(b != std::string::npos);
  REQUIRE(e != std::string::npos);
  CHECK(doc.substr(b + begin.size(), e - b - begin.size()) == cell::app::line_schema_markdown());
}

TEST_CASE("the shipped line files validate") {
  for (const char* f : {"config/sim-line.yaml", "config/sim-head-line.yaml"}) {
    CAPTURE(f);
    const auto c = load_line_file(fs::path(CELL_SOURCE_DIR) / f);
    REQUIRE_MESSAGE(c.has_value(), c.error().message());
    CHECK(c.value().simulated());
  }
}

TEST_CASE("a line file of each camera and device kind validates") {
  TempDir tmp;
  const std::string lib = "recipes:\n  library: " CELL_SOURCE_DIR "/recipes/products\n  active: gear20\n";
  const std::vector<std::pair<std::string, std::string>> files{
      {"sim", "camera:\n  kind: sim\n  width_px: 800\n  height_px: 600\nsim:\n  products: [gear]\n  parts: 5\n"},
      {"file", kFileCamera},
      {"file recorded", "camera:\n  kind: file\n  path: rec\n  sidecar: rec/frames.jsonl\n" + lib +
                            "reject_output:\n  kind: none\nconfirm_input:\n  kind: none\nencoder:\n  kind: recorded\n"},
      {"aravis gpio quadrature", "camera:\n  kind: aravis\n  id: Fake-1\n  pixel_format: Mono12\n  exposure_us: 200\n"
                                 "  trigger: hardware\n  trigger_source: Line1\n  timestamps: device\n" + lib +
                                 "reject_output:\n  kind: gpio\n  chip: gpiochip0\n  line: 17\n  active_low: true\n"
                                 "confirm_input:\n  kind: gpio\n  chip: gpiochip0\n  line: 18\n"
                                 "encoder:\n  kind: quadrature\n  line_a: 5\n  line_b: 6\n  mm_per_count: 0.05\n"},
      {"v4l2 modbus", "camera:\n  kind: v4l2\n  device: /dev/video0\n  reconnect: false\n" + lib +
                          "reject_output:\n  kind: modbus_coil\n  host: 127.0.0.1\n  port: 1502\n  address: 3\n"
                          "confirm_input:\n  kind: modbus_input\n  host: 127.0.0.1\n  port: 1502\n  address: 4\n"
                          "encoder:\n  kind: modbus_counter\n  host: 127.0.0.1\n  port: 1502\n  address: 10\n"
                          "  bits: 32\n  word_order: low_first\n  mm_per_count: 0.1\n"},
      {"plc allow list", kFileCamera + "plc:\n  enabled: true\n  bind: 10.0.0.5\n  port: 502\n  writes: allow_list\n"
                                       "  allow: [10.0.0.10, 10.0.0.11]\n  watchdog_ms: 300\n"},
      {"plc any", kFileCamera + "plc:\n  enabled: true\n  bind: 0.0.0.0\n  writes: any\n"},
      {"services", kFileCamera + "control:\n  socket: /run/cell/control.sock\nrecords:\n  db: cell.db\n"
                                 "loop:\n  clock: wall\n  max_frame_lag_ms: 80\n"},
      {"sim head", "camera:\n  kind: sim\nhead:\n  kind: sim\n  law: region_division\n  rule: largest\n  true_lag_ms: 30\n"},
      {"pelco_d head", kFileCamera + "head:\n  kind: pelco_d\n  device: /dev/ttyS0\n  baud: 2400\n  address: 7\n"
                                     "  pan_sign: -1\n  max_speed_deg_s: 60\n  lost_after_s: 0\n"},
      {"maestro head", kFileCamera + "head:\n  kind: maestro\n  device: /dev/ttyACM1\n  pan_min_us: 600\n  tilt_channel: 3\n"},
      {"pwm head", kFileCamera + "head:\n  kind: pwm\n  chip: /sys/class/pwm/pwmchip1\n  tilt_max_us: 2200\n  period_ns: 20000000\n"},
      {"gpio part sensor", kFileCamera + "head:\n  kind: pelco_d\n  device: /dev/ttyS0\n  max_speed_deg_s: 60\n  arrangement: inspection_on_head\n"
                                         "part_sensor:\n  kind: gpio\n  chip: gpiochip0\n  line: 22\n  active_low: true\n"
                                         "  upstream_mm: 150\n"},
      {"modbus part sensor", kFileCamera + "head:\n  kind: maestro\n  device: /dev/ttyACM0\n  arrangement: inspection_on_head\n"
                                           "part_sensor:\n  kind: modbus_input\n  host: 127.0.0.1\n  port: 1502\n  address: 6\n"},
      {"sim part sensor", "camera:\n  kind: sim\nhead:\n  kind: sim\n  arrangement: inspection_on_head\n"
                          "part_sensor:\n  kind: sim\n  upstream_mm: 80\n"},
  };
  for (const auto& [name, text] : files) {
    CAPTURE(name);
    const auto c = load_line_file(write(tmp.path(), "ok.yaml", text));
    REQUIRE_MESSAGE(c.has_value(), c.error().message());
  }
  const auto rec = load_line_file(write(tmp.path(), "r.yaml", files[2].second));
  REQUIRE(rec.has_value());
  CHECK(rec.value().field_io.encoder == cell::app::EncoderKind::recorded);
  CHECK(rec.value().camera_config.file.path == (tmp.path() / "rec").string());  // from the file's folder
  const auto plc = load_line_file(write(tmp.path(), "p.yaml", files[5].second));
  REQUIRE(plc.has_value());
  CHECK(plc.value().plc_server.write_allow_list.size() == 2);
  const auto head = load_line_file(write(tmp.path(), "h.yaml", files[8].second));
  REQUIRE(head.has_value());
  CHECK(head.value().head.kind == cell::app::HeadKind::sim);
  CHECK(head.value().head.aim.law == cell::tracking::AimLaw::region_division);
  CHECK(head.value().head.aim.rule == cell::tracking::TargetRule::largest);
  CHECK(head.value().head.sim_lag_ms == 30.0);
  const auto pelco = load_line_file(write(tmp.path(), "pd.yaml", files[9].second));
  REQUIRE(pelco.has_value());
  CHECK(pelco.value().head.pelco_d.address == 7);
  CHECK(pelco.value().head.pelco_d.pan_sign == -1);
  CHECK(pelco.value().head.aim.lost_after_s == 0.0);
  const auto maestro = load_line_file(write(tmp.path(), "m.yaml", files[10].second));
  REQUIRE(maestro.has_value());
  CHECK(maestro.value().head.maestro.pan.min_us == 600.0);
  CHECK(maestro.value().head.maestro.tilt.channel == 3);
  CHECK(load_line_file(write(tmp.path(), "none.yaml", kFileCamera)).value().head.kind == cell::app::HeadKind::none);
  const auto sensor = load_line_file(write(tmp.path(), "ps.yaml", files[12].second));
  REQUIRE(sensor.has_value());
  CHECK(sensor.value().field_io.part_sensor == cell::app::PartSensorKind::gpio);
  CHECK(sensor.value().field_io.part_sensor_gpio.line == 22);
  CHECK(sensor.value().field_io.part_sensor_gpio.active_low);
  CHECK(sensor.value().field_io.part_sensor_upstream_mm == 150.0);
  const auto polled = load_line_file(write(tmp.path(), "pm.yaml", files[13].second));
  REQUIRE(polled.has_value());
  CHECK(polled.value().field_io.part_sensor_modbus.address == 6);
  CHECK(load_line_file(write(tmp.path(), "nos.yaml", kFileCamera)).value().field_io.part_sensor == cell::app::PartSensorKind::none);
}

TEST_CASE("every malformed line file gets its own clear error, naming the file, the key and its line") {
  TempDir tmp;
  struct Bad {
    std::string text;
    std::string expect;  // a part of the message
  };
  const std::vector<Bad> cases{
      {"cameras:\n  kind: sim\n", "cameras: expected one of the sections line, camera,"},
      {"camera: sim\n", ":1: camera: expected a mapping of keys, got 'sim'"},
      {"camera:\n  kind: gige\n", ":2: camera.kind: expected one of sim, file, aravis, v4l2, got 'gige'"},
      {"camera:\n  width_px: 640\n", "camera.kind: expected one of sim, file, aravis, v4l2, got nothing"},
      {"camera:\n  kind: sim\n  width_px: 32\n", ":3: camera.width_px: expected an integer in [64, 8192], got '32'"},
      {"camera:\n  kind: sim\n  width_px: 640.5\n", ":3: camera.width_px: expected an integer in [64, 8192], got '640.5'"},
      {"camera:\n  kind: sim\n  frame_rate_hz: fast\n", ":3: camera.frame_rate_hz: expected a number in [0, 1000], got 'fast'"},
      {"camera:\n  kind: sim\n  frame_rate_hz: .nan\n", ":3: camera.frame_rate_hz: expected a number"},
      {"camera:\n  kind: sim\n  path: a.mkv\n", ":3: camera.path: expected a key of camera kind sim:"},
      {"camera:\n  kind: file\n  id: Fake-1\n", ":3: camera.id: expected a key of camera kind file:"},
      {"camera:\n  kind: aravis\n  trigger: sometimes\n", ":3: camera.trigger: expected one of free_running, software, hardware"},
      {"camera:\n  kind: sim\n  timeout_ms: -5\n", ":3: camera.timeout_ms: expected a number in [0, 60000]"},
      {"camera:\n  kind: sim\n  roi:\n    x: 3\n", ":4: camera.roi.x: expected a key of camera (one level), got a nested mapping"},
      {"camera:\n  kind: file\n" + kFileCamera.substr(kFileCamera.find("recipes")), "camera.path: expected the footage's path, got nothing"},
      {"camera:\n  kind: v4l2\n  reconnect: maybe\n", ":3: camera.reconnect: expected true or false, got 'maybe'"},
      {"calibration:\n  px_per_mm: 0\n", ":2: calibration.px_per_mm: expected a number in [0.1, 100], got '0'"},
      {"calibration:\n  file: no-such-calibration.yaml\n", ":2: calibration.file: expected a calibration file that loads, got "},
      {"recipes:\n  library: 7\n  active: ''\n", ":3: recipes.active: expected a string of 1 to 32 characters"},
      {"zone:\n  trigger_x_mm: 50\n  exit_x_mm: 10\n", "zone.exit_x_mm: expected a line downstream of zone.trigger_x_mm"},
      {"zone:\n  exit_x_mm: 400\n", "reject.arm_x_mm: expected an arm downstream of the zone's exit"},
      {"reject:\n  arm_x_mm: 0\n", ":2: reject.arm_x_mm: expected a number in [1, 100000], got '0'"},
      {"reject:\n  latency: 15\n", ":2: reject.latency: expected a key of reject: arm_x_mm, latency_ms, strike_tolerance_mm"},
      {"reject:\n  strike_tolerance_mm: 0.5\n  aim_budget_mm: 0.6\n",
       "reject.aim_budget_mm: expected less than reject.strike_tolerance_mm (0.5 mm): the pulse's timing needs some of the tolerance, got '0.6'"},
      {"reject_output:\n  kind: relay\n", ":2: reject_output.kind: expected one of sim, gpio, modbus_coil, none, got 'relay'"},
      {"reject_output:\n  kind: gpio\n  host: 10.0.0.5\n", ":3: reject_output.host: expected a key of reject_output kind gpio"},
      {"reject_output:\n  kind: modbus_coil\n  port: 70000\n", ":3: reject_output.port: expected an integer in [1, 65535], got '70000'"},
      {"reject_output:\n  kind: sim\n  pulse_ms: 0\n", ":3: reject_output.pulse_ms: expected a number in [1, 1000], got '0'"},
      {"confirm_input:\n  kind: none\n  window_ms: 100\n", ":3: confirm_input.window_ms: expected a key of confirm_input kind none"},
      {"encoder:\n  kind: quadrature\n  line_a: 4\n  line_b: 4\n", ":4: encoder.line_b: expected a line other than line_a"},
      {"encoder:\n  kind: modbus_counter\n  bits: 24\n", ":3: encoder.bits: expected 16 or 32"},
      {"encoder:\n  kind: modbus_counter\n  word_order: middle\n", ":3: encoder.word_order: expected one of high_first, low_first"},
      {"encoder:\n  kind: recorded\n", "encoder.kind: expected an encoder of the line (recorded is the footage's belt"},
      {kFileCamera + "encoder:\n  kind: sim\n", "duplicate"},
      {"camera:\n  kind: file\n  path: x\nrecipes:\n  active: gear20\nreject_output:\n  kind: sim\n",
       "reject_output.kind: expected gpio, modbus_coil or none (the simulated arm needs the simulated line), got 'sim'"},
      {"camera:\n  kind: file\n  path: x\nreject_output:\n  kind: none\nconfirm_input:\n  kind: none\nencoder:\n  kind: configured_speed\n",
       "recipes.active: expected the recipe to start with, by name or number"},
      {kFileCamera + "sim:\n  parts: 5\n", "sim: expected no sim section: the camera is not the simulator's"},
      {"head:\n  kind: gimbal\n", ":2: head.kind: expected one of none, sim, pelco_d, maestro, pwm, got 'gimbal'"},
      {"head:\n  kind: none\n  law: predictive\n", ":3: head.law: expected a key of head kind none: kind"},
      {"head:\n  kind: sim\n  law: fuzzy\n", ":3: head.law: expected one of region_division, predictive, got 'fuzzy'"},
      {"head:\n  kind: sim\n  home_tolerance_deg: 0\n", ":3: head.home_tolerance_deg: expected a number in [0.001, 5], got '0'"},
      {"head:\n  kind: sim\n  device: /dev/ttyS0\n", ":3: head.device: expected a key of head kind sim:"},
      {"head:\n  kind: sim\n  pan_min_deg: 10\n  pan_max_deg: 5\n", ":4: head.pan_max_deg: expected above head.pan_min_deg, got '5'"},
      {"head:\n  kind: sim\n  tolerance_fraction: 0\n", ":3: head.tolerance_fraction: expected a number in [0.01, 1], got '0'"},
      {kFileCamera + "head:\n  kind: sim\n", "head.kind: expected pelco_d, maestro, pwm or none (the simulated head needs the simulated line), got 'sim'"},
      {kFileCamera + "head:\n  kind: pelco_d\n  pan_sign: 0\n", "head.pan_sign: expected 1 or -1"},
      {kFileCamera + "head:\n  kind: pelco_d\n  baud: 1234\n", "head.baud: expected 1234 is not a serial rate"},
      {kFileCamera + "head:\n  kind: pelco_d\n  max_speed_deg_s: 200\n",
       "head.max_speed_deg_s: expected at most positioning_speed_deg_s"},
      {kFileCamera + "head:\n  kind: maestro\n  pan_min_us: 2000\n  pan_max_us: 1000\n", "head.pan_min_us: expected within 500..2400 us, min below max"},
      {"part_sensor:\n  kind: camera\n", ":2: part_sensor.kind: expected one of none, sim, gpio, modbus_input, got 'camera'"},
      {"head:\n  kind: sim\n  arrangement: follow_camera\npart_sensor:\n  kind: sim\n",
       "part_sensor.kind: expected none: a part sensor tells only a head carrying the inspection camera"},
      {kFileCamera + "part_sensor:\n  kind: sim\n", "part_sensor.kind: expected gpio, modbus_input or none (the simulated sensor needs the simulated line), got 'sim'"},
      {"part_sensor:\n  kind: gpio\n  upstream_mm: 0\n", ":3: part_sensor.upstream_mm: expected a number in [1, 10000], got '0'"},
      {"sim:\n  products: [can, bottle]\n", "sim.products: expected a list of can, gear, got 'bottle'"},
      {"sim:\n  products: can\n", ":2: sim.products: expected a list of can, gear, got 'can'"},
      {"sim:\n  parts: 0\n", ":2: sim.parts: expected an integer in [1, 10000000], got '0'"},
      {kFileCamera + "plc:\n  enabled: true\n  bind: 0.0.0.0\n",
       "plc.bind: expected loopback, or the PLC's address in plc.allow, or plc.writes: any (or none) said explicitly, got '0.0.0.0'"},
      {kFileCamera + "plc:\n  enabled: true\n  allow: [300.1.1.1]\n", "plc.allow: expected IPv4 addresses, got '300.1.1.1'"},
      {"plc:\n  writes: any\n  allow: [10.0.0.1]\n", "plc.writes: expected allow_list, since plc.allow is given"},
      {"plc:\n  writes: everyone\n", ":2: plc.writes: expected one of allow_list, any, none, got 'everyone'"},
      {"plc:\n  port: 502\n  port: 503\n", "duplicate"},
      {"loop:\n  clock: sundial\n", ":2: loop.clock: expected one of auto, virtual, wall, got 'sundial'"},
      {"loop:\n  cpu: -2\n", ":2: loop.cpu: expected an integer in [-1, 4095], got '-2'"},
      {"line:\n  name: &a cell\nrecords:\n  db: *a\n", "alias"},
      {"line:\n  name: !!str cell\n", "tag"},
      {"", ""},
  };
  std::set<std::string> messages;
  int index = 0;
  for (const Bad& b : cases) {
    if (b.text.empty()) continue;
    CAPTURE(b.text);
    const fs::path file = write(tmp.path(), "bad" + std::to_string(index++) + ".yaml", b.text);
    const auto c = load_line_file(file);
    REQUIRE_FALSE(c.has_value());
    const std::string m = c.error().message();
    CAPTURE(m);
    CHECK(m.find(file.string()) == 0);  // the file first
    CHECK(m.find(b.expect) != std::string::npos);
    messages.insert(m.substr(file.string().size()));
  }
  CHECK(index >= 30);
  CHECK(messages.size() == static_cast<std::size_t>(index));  // each its own error
}

TEST_CASE("cell line check prints a configuration that reads back to the same") {
  TempDir tmp;
  auto c = load_line_file(fs::path(CELL_SOURCE_DIR) / "config/sim-line.yaml");
  REQUIRE(c.has_value());
  const std::string printed = cell::app::to_yaml(cell::app::resolved(c.value()));
  const fs::path again = write(tmp.path(), "again.yaml", printed);
  const auto d = load_line_file(again);
  REQUIRE_MESSAGE(d.has_value(), d.error().message());
  CHECK(cell::app::to_yaml(cell::app::resolved(d.value())) == printed);
  CHECK(printed.find("trigger_x_mm: ") != std::string::npos);  // derived values filled in
  CHECK(printed.find("axis_x_px: 320") != std::string::npos);
}

TEST_CASE("cell run sets who may write the PLC map from the command line, with the line file's checks") {
  using cell_tests::run_cell;
  const std::string base = "run --line " CELL_SOURCE_DIR "/config/sim-line.yaml --modbus 0 --product gear --parts 2 ";
  struct Refused {
    std::string args, says;
  };
  const std::vector<Refused> refused = {
      // 192.0.2.0/24 is documentation-only: refused before any bind, nothing leaves loopback.
      {"--modbus-bind 192.0.2.10", "writes: a server bound to 192.0.2.10 (not loopback) with no write_allow_list"},
      {"--modbus-bind 192.0.2.10 --modbus-writes allow_list", "writes: a server bound to 192.0.2.10 (not loopback)"},
      {"--modbus-allow 300.1.2.3", "write_allow_list: expected IPv4 addresses, got '300.1.2.3'"},
      {"--modbus-writes none --modbus-allow 127.0.0.1", "--modbus-writes: allow_list, since writers are listed"},
      {"--modbus-writes everyone", "--modbus-writes"},
  };
  for (const auto& r : refused) {
    INFO(r.args);
    const auto run = run_cell(base + r.args);
    CHECK(run.status != 0);
    CHECK(run.out.find(r.says) != std::string::npos);
    CHECK(run.out.find("parts seen") == std::string::npos);  // no line ran
  }
  for (const std::string taken : {"--modbus-writes none", "--modbus-writes any", "--modbus-allow 127.0.0.1"}) {
    INFO(taken);
    const auto run = run_cell(base + taken);
    CHECK(run.status == 0);
    CHECK(run.out.find("cell: error") == std::string::npos);
    CHECK(run.out.find("parts seen") != std::string::npos);
  }
}
