// The line file: every key declared once below (section, the kinds it belongs to, type, unit,
// range, description, and where it lives in LineConfig), read through the guarded YAML reader.
// A key's default is what LineConfig holds before the file is read, so the struct is the one
// source of every default, the docs print it, and `cell line check` shows it.
#include "cell/app/line_file.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <set>
#include <sstream>

#include <fmt/format.h>

#include "safe_input/yaml.hpp"

namespace cell::app {
namespace {

using safe_input::Entry;
using safe_input::InputError;
using safe_input::Kind;

enum class Type { number, integer, boolean, text, choice, path, list };

struct Key {
  std::string section;
  std::string name;
  std::vector<std::string> kinds;  // the section's `kind` values it belongs to; empty = all
  Type type;
  std::string unit;
  double lo = 0, hi = 0;           // number/integer: range; text: longest
  std::string choices;             // choice: "a|b|c"
  std::string description;
  std::function<void(LineConfig&, const Entry&)> set;
  std::function<std::string(const LineConfig&)> show;  // "" = not set (default_note says what then)
  std::string default_note;        // the docs' default when it is derived, not a value
  std::string dotted() const { return section + "." + name; }
};

// Shortest text that reads back as the same double.
std::string num_text(double v) {
  if (v == std::floor(v) && std::fabs(v) < 1e15) return std::to_string(static_cast<long long>(v));
  char buf[32];
  for (int prec = 1; prec <= 17; ++prec) {
    std::snprintf(buf, sizeof buf, "%.*g", prec, v);
    if (std::strtod(buf, nullptr) == v) break;
  }
  return buf;
}

double num(const Entry& e) { return *safe_input::to_double(e); }
std::int64_t integer(const Entry& e) { return *safe_input::to_int(e); }
bool flag(const Entry& e) { return *safe_input::to_bool(e); }

using Kinds = std::vector<std::string>;

// Builders: `acc` is a generic lambda returning a reference to the field, for a config or a const one.
template <class Acc>
Key number(std::string section, std::string name, Kinds kinds, std::string unit, double lo, double hi,
           std::string description, Acc acc) {
  return {std::move(section), std::move(name), std::move(kinds), Type::number, std::move(unit), lo, hi, "",
          std::move(description),
          [acc](LineConfig& c, const Entry& e) { acc(c) = num(e); },
          [acc](const LineConfig& c) { return num_text(acc(c)); }, ""};
}

// A time kept in ns, written in ms.
template <class Acc>
Key millis(std::string section, std::string name, Kinds kinds, double lo, double hi, std::string description, Acc acc) {
  return {std::move(section), std::move(name), std::move(kinds), Type::number, "ms", lo, hi, "",
          std::move(description),
          [acc](LineConfig& c, const Entry& e) { acc(c) = plc_io::ns_from_ms(num(e)); },
          [acc](const LineConfig& c) { return num_text(plc_io::ms_from_ns(acc(c))); }, ""};
}

template <class Acc>
Key optional_number(std::string section, std::string name, Kinds kinds, std::string unit, double lo, double hi,
                    std::string description, std::string default_note, Acc acc) {
  return {std::move(section), std::move(name), std::move(kinds), Type::number, std::move(unit), lo, hi, "",
          std::move(description),
          [acc](LineConfig& c, const Entry& e) { acc(c) = num(e); },
          [acc](const LineConfig& c) { return acc(c) ? num_text(*acc(c)) : std::string(); }, std::move(default_note)};
}

template <class Acc>
Key integral(std::string section, std::string name, Kinds kinds, std::string unit, double lo, double hi,
             std::string description, Acc acc) {
  return {std::move(section), std::move(name), std::move(kinds), Type::integer, std::move(unit), lo, hi, "",
          std::move(description),
          [acc](LineConfig& c, const Entry& e) {
            using T = std::remove_reference_t<decltype(acc(c))>;
            acc(c) = static_cast<T>(integer(e));
          },
          [acc](const LineConfig& c) { return std::to_string(static_cast<long long>(acc(c))); }, ""};
}

template <class Acc>
Key boolean(std::string section, std::string name, Kinds kinds, std::string description, Acc acc) {
  return {std::move(section), std::move(name), std::move(kinds), Type::boolean, "", 0, 0, "", std::move(description),
          [acc](LineConfig& c, const Entry& e) { acc(c) = flag(e); },
          [acc](const LineConfig& c) { return std::string(acc(c) ? "true" : "false"); }, ""};
}

template <class Acc>
Key text(std::string section, std::string name, Kinds kinds, double longest, std::string description, Acc acc,
         std::string default_note = "") {
  return {std::move(section), std::move(name), std::move(kinds), Type::text, "", 0, longest, "", std::move(description),
          [acc](LineConfig& c, const Entry& e) { acc(c) = e.text; },
          [acc](const LineConfig& c) { return std::string(acc(c)); }, std::move(default_note)};
}

template <class Acc>
Key path(std::string section, std::string name, Kinds kinds, std::string description, Acc acc,
         std::string default_note = "") {
  return {std::move(section), std::move(name), std::move(kinds), Type::path, "", 0, 4096, "", std::move(description),
          [acc](LineConfig& c, const Entry& e) { acc(c) = e.text; },
          [acc](const LineConfig& c) { return std::filesystem::path(acc(c)).string(); }, std::move(default_note)};
}

// A choice between named values of an enum (or of a string), in the order of `names`.
template <class Acc>
Key choice(std::string section, std::string name, Kinds kinds, std::vector<std::string> names, std::string description,
           Acc acc) {
  std::string joined;
  for (const auto& n : names) joined += (joined.empty() ? "" : "|") + n;
  return {std::move(section), std::move(name), std::move(kinds), Type::choice, "", 0, 0, joined, std::move(description),
          [acc, names](LineConfig& c, const Entry& e) {
            using T = std::remove_reference_t<decltype(acc(c))>;
            const auto i = std::find(names.begin(), names.end(), e.text) - names.begin();
            if constexpr (std::is_same_v<T, std::string>) acc(c) = e.text;
            else acc(c) = static_cast<T>(i);
          },
          [acc, names](const LineConfig& c) {
            using T = std::remove_cvref_t<decltype(acc(c))>;
            if constexpr (std::is_same_v<T, std::string>) return acc(c);
            else return names.at(static_cast<std::size_t>(acc(c)));
          },
          ""};
}

template <class Acc>
Key list(std::string section, std::string name, Kinds kinds, std::string choices, std::string description, Acc acc) {
  return {std::move(section), std::move(name), std::move(kinds), Type::list, "", 0, 64, std::move(choices),
          std::move(description),
          [acc](LineConfig& c, const Entry& e) { acc(c) = e.items; },
          [acc](const LineConfig& c) {
            std::string s = "[";
            for (const auto& v : acc(c)) s += (s.size() > 1 ? ", " : "") + v;
            return s + "]";
          },
          ""};
}

// The link keys a Modbus device's section shares (host, port, unit, timeouts).
template <class Link>
void add_link_keys(std::vector<Key>& k, const std::string& section, const std::string& kind, Link link) {
  k.push_back(text(section, "host", {kind}, 253, "The remote I/O device's address.",
                   [link](auto& c) -> auto& { return link(c).host; }));
  k.push_back(integral(section, "port", {kind}, "", 1, 65535, "Its Modbus TCP port.",
                       [link](auto& c) -> auto& { return link(c).port; }));
  k.push_back(integral(section, "unit", {kind}, "", 0, 255, "Its unit id.",
                       [link](auto& c) -> auto& { return link(c).unit_id; }));
  k.push_back(millis(section, "response_timeout_ms", {kind}, 1, 10000, "How long a request may take.",
                     [link](auto& c) -> auto& { return link(c).response_timeout_ns; }));
  k.push_back(millis(section, "reconnect_interval_ms", {kind}, 0, 60000, "A lost link is retried at most this often.",
                     [link](auto& c) -> auto& { return link(c).reconnect_interval_ns; }));
}

// One hobby servo's calibration (pan_tilt_servo.hpp), for the Maestro and the PWM head.
template <class Axis>
void add_servo_keys(std::vector<Key>& k, const std::string& kind, const std::string& axis, Axis acc) {
  const Kinds kinds{kind};
  k.push_back(integral("head", axis + "_channel", kinds, "", 0, 23, "The " + axis + " servo's channel.",
                       [acc](auto& c) -> auto& { return acc(c).channel; }));
  k.push_back(number("head", axis + "_min_us", kinds, "us", 500, 2400, "The " + axis + " servo's calibrated low end point.",
                     [acc](auto& c) -> auto& { return acc(c).min_us; }));
  k.push_back(number("head", axis + "_max_us", kinds, "us", 500, 2400, "The " + axis + " servo's calibrated high end point.",
                     [acc](auto& c) -> auto& { return acc(c).max_us; }));
  k.push_back(number("head", axis + "_deg_at_min_us", kinds, "deg", -180, 180, "The " + axis + " angle at the low end point.",
                     [acc](auto& c) -> auto& { return acc(c).deg_at_min_us; }));
  k.push_back(number("head", axis + "_deg_at_max_us", kinds, "deg", -180, 180, "The " + axis + " angle at the high end point.",
                     [acc](auto& c) -> auto& { return acc(c).deg_at_max_us; }));
  k.push_back(number("head", axis + "_speed_deg_s", kinds, "deg/s", 1, 5000,
                     "The " + axis + " servo's calibrated speed (MG996R: 60 deg in 0.12 s = 500).",
                     [acc](auto& c) -> auto& { return acc(c).speed_deg_s; }));
}

void add_head_keys(std::vector<Key>& k) {
  const Kinds any{"sim", "pelco_d", "maestro", "pwm"};
  const std::string h = "head";
  k.push_back(choice(h, "law", any, {"region_division", "predictive"},
                     "region_division: seed 000's tolerance area and discrete moves; predictive: belt speed and the "
                     "part's belt coordinate fed forward, the pixel error corrected.",
                     [](auto& c) -> auto& { return c.head.aim.law; }));
  k.push_back(choice(h, "rule", any, {"largest", "longest_window"},
                     "Which accepted part in view to follow: the largest (the seed's) or the one with the longest "
                     "remaining follow window.",
                     [](auto& c) -> auto& { return c.head.aim.rule; }));
  k.push_back(choice(h, "arrangement", any, {"inspection_on_head", "follow_camera"},
                     "follow_camera: a fixed inspection camera and a second camera on the head that follows accepted "
                     "parts downstream; inspection_on_head: the seed's one camera on the head, frames inspected only "
                     "at home, the head home again before the next part enters.",
                     [](auto& c) -> auto& { return c.head.aim.arrangement; }));
  k.push_back(number(h, "home_pan_deg", any, "deg", -180, 180, "The head's waiting pose (servo heads park there), pan.",
                     [](auto& c) -> auto& { return c.head.aim.home.pan_deg; }));
  k.push_back(number(h, "home_tilt_deg", any, "deg", -180, 180, "The head's waiting pose, tilt.",
                     [](auto& c) -> auto& { return c.head.aim.home.tilt_deg; }));
  k.push_back(number(h, "pan_min_deg", any, "deg", -180, 180, "The head's reach: lowest pan.",
                     [](auto& c) -> auto& { return c.head.aim.limits.pan_min_deg; }));
  k.push_back(number(h, "pan_max_deg", any, "deg", -180, 180, "Highest pan.", [](auto& c) -> auto& { return c.head.aim.limits.pan_max_deg; }));
  k.push_back(number(h, "tilt_min_deg", any, "deg", -180, 180, "Lowest tilt.", [](auto& c) -> auto& { return c.head.aim.limits.tilt_min_deg; }));
  k.push_back(number(h, "tilt_max_deg", any, "deg", -180, 180, "Highest tilt.", [](auto& c) -> auto& { return c.head.aim.limits.tilt_max_deg; }));
  k.push_back(number(h, "max_speed_deg_s", any, "deg/s", 0.1, 5000, "The fastest the controller moves an axis.",
                     [](auto& c) -> auto& { return c.head.aim.limits.max_speed_deg_s; }));
  k.push_back(number(h, "max_accel_deg_s2", any, "deg/s2", 1, 1e6, "The largest change of an axis' speed.",
                     [](auto& c) -> auto& { return c.head.aim.limits.max_accel_deg_s2; }));
  k.push_back(integral(h, "image_width_px", any, "px", 16, 8192, "The head camera's frame width.",
                       [](auto& c) -> auto& { return c.head.aim.image_width_px; }));
  k.push_back(integral(h, "image_height_px", any, "px", 16, 8192, "The head camera's frame height.",
                       [](auto& c) -> auto& { return c.head.aim.image_height_px; }));
  k.push_back(number(h, "tolerance_fraction", any, "", 0.01, 1,
                     "The tolerance area: this fraction of the width and of the height around the centre (0.25: 1/16 "
                     "of the frame, the seed's).",
                     [](auto& c) -> auto& { return c.head.aim.tolerance_fraction; }));
  k.push_back(number(h, "lag_s", any, "s", 0, 1, "The head's command-to-motion lag, as the controller plans with it.",
                     [](auto& c) -> auto& { return c.head.aim.head_lag_s; }));
  k.push_back(number(h, "home_tolerance_deg", any, "deg", 0.001, 5,
                     "inspection_on_head: a frame is inspected only when the head's pose at its exposure is this close "
                     "to home on each axis (frames away are not inspected, and teach the detector nothing).",
                     [](auto& c) -> auto& { return c.head.home_tolerance_deg; }));
  k.push_back(boolean(h, "track_away", any,
                      "inspection_on_head: frames taken away from home are detected in (against the belt's own level) "
                      "and their parts, placed through the head's pose, confirm the tracks; false: they are only counted.",
                      [](auto& c) -> auto& { return c.head.track_away; }));
  k.push_back(number(h, "return_margin_s", any, "s", 0, 10, "inspection_on_head: home this long before the next part enters.",
                     [](auto& c) -> auto& { return c.head.aim.return_margin_s; }));
  k.push_back(number(h, "min_follow_s", any, "s", 0, 60, "A shorter follow window is not started.",
                     [](auto& c) -> auto& { return c.head.aim.min_follow_s; }));
  k.push_back(number(h, "correction_gain", any, "", 0, 1, "predictive: share of the seen belt-coordinate error taken per frame.",
                     [](auto& c) -> auto& { return c.head.aim.correction_gain; }));
  k.push_back(number(h, "settle_deg", any, "deg", 0.001, 10, "The head has arrived within this (region division waits for it).",
                     [](auto& c) -> auto& { return c.head.aim.settle_deg; }));
  k.push_back(number(h, "lost_after_s", any, "s", 0, 60,
                     "A followed part the head camera has not seen this long is given up; 0: never (fed forward only, "
                     "e.g. a real head whose camera's frames the cell does not take yet).",
                     [](auto& c) -> auto& { return c.head.aim.lost_after_s; }));
  k.push_back(number(h, "focal_px", any, "px", 10, 1e5,
                     "Without a calibration's head section: the head camera's focal length.",
                     [](auto& c) -> auto& { return c.head.focal_px; }));
  k.push_back(number(h, "pivot_height_mm", any, "mm", 1, 1e4,
                     "Without a calibration's head section: the pivot's height above the belt, over the optical axis.",
                     [](auto& c) -> auto& { return c.head.pivot_height_mm; }));
  k.push_back(number(h, "camera_below_pivot_mm", any, "mm", 0, 1e4,
                     "Without a calibration's head section: the camera's distance below the pivot.",
                     [](auto& c) -> auto& { return c.head.camera_below_pivot_mm; }));
  k.push_back(number(h, "true_lag_ms", {"sim"}, "ms", 0, 1000, "The simulated head's true command-to-motion lag.",
                     [](auto& c) -> auto& { return c.head.sim_lag_ms; }));
  // pelco_d
  const Kinds pd{"pelco_d"};
  k.push_back(text(h, "device", pd, 256, "The serial port.", [](auto& c) -> auto& { return c.head.pelco_d.device; }));
  k.push_back(integral(h, "baud", pd, "baud", 50, 4000000, "Serial rate (Pelco-D: 2400-9600).",
                       [](auto& c) -> auto& { return c.head.pelco_d.baud; }));
  k.push_back(integral(h, "address", pd, "", 1, 255, "The head's Pelco-D address.", [](auto& c) -> auto& { return c.head.pelco_d.address; }));
  k.push_back(number(h, "pan_zero_deg", pd, "deg", 0, 360, "Head pan angle = pan_sign x cell angle + this.",
                     [](auto& c) -> auto& { return c.head.pelco_d.pan_zero_deg; }));
  k.push_back(number(h, "tilt_zero_deg", pd, "deg", 0, 360, "Head tilt angle = tilt_sign x cell angle + this.",
                     [](auto& c) -> auto& { return c.head.pelco_d.tilt_zero_deg; }));
  k.push_back(integral(h, "pan_sign", pd, "", -1, 1, "1 or -1: the head's pan direction against the cell's.",
                       [](auto& c) -> auto& { return c.head.pelco_d.pan_sign; }));
  k.push_back(integral(h, "tilt_sign", pd, "", -1, 1, "1 or -1: the head's tilt direction against the cell's.",
                       [](auto& c) -> auto& { return c.head.pelco_d.tilt_sign; }));
  k.push_back(number(h, "positioning_speed_deg_s", pd, "deg/s", 0.1, 5000,
                     "How fast the head goes to an absolute position (its datasheet): max_speed_deg_s may not exceed it.",
                     [](auto& c) -> auto& { return c.head.pelco_d.positioning_speed_deg_s; }));
  k.push_back(number(h, "jog_max_speed_deg_s", pd, "deg/s", 0.1, 5000, "The head's speed at move speed byte 0x3F.",
                     [](auto& c) -> auto& { return c.head.pelco_d.jog_max_speed_deg_s; }));
  k.push_back(number(h, "reply_timeout_ms", pd, "ms", 1, 10000, "A head that does not answer this long is the head fault.",
                     [](auto& c) -> auto& { return c.head.pelco_d.reply_timeout_ms; }));
  // maestro
  const Kinds ma{"maestro"};
  k.push_back(text(h, "device", ma, 256, "The Maestro's command port.", [](auto& c) -> auto& { return c.head.maestro.device; }));
  k.push_back(integral(h, "baud", ma, "baud", 50, 4000000, "Serial rate (the Maestro detects it; USB: any).",
                       [](auto& c) -> auto& { return c.head.maestro.baud; }));
  k.push_back(number(h, "reply_timeout_ms", ma, "ms", 1, 10000, "A controller that does not answer this long is the head fault.",
                     [](auto& c) -> auto& { return c.head.maestro.reply_timeout_ms; }));
  add_servo_keys(k, "maestro", "pan", [](auto& c) -> auto& { return c.head.maestro.pan; });
  add_servo_keys(k, "maestro", "tilt", [](auto& c) -> auto& { return c.head.maestro.tilt; });
  // pwm
  const Kinds pw{"pwm"};
  k.push_back(path(h, "chip", pw, "The PWM chip's sysfs folder (/sys/class/pwm/pwmchipN).",
                   [](auto& c) -> auto& { return c.head.pwm.chip; }));
  k.push_back(number(h, "period_ns", pw, "ns", 1e6, 1e8, "The servo frame (20 ms: 50 Hz).",
                     [](auto& c) -> auto& { return c.head.pwm.period_ns; }));
  k.push_back(number(h, "export_timeout_ms", pw, "ms", 1, 60000, "How long an exported channel may take to appear.",
                     [](auto& c) -> auto& { return c.head.pwm.export_timeout_ms; }));
  add_servo_keys(k, "pwm", "pan", [](auto& c) -> auto& { return c.head.pwm.pan; });
  add_servo_keys(k, "pwm", "tilt", [](auto& c) -> auto& { return c.head.pwm.tilt; });
}

struct Section {
  std::string name;
  std::vector<std::string> kinds;  // empty: the section has no `kind`
  std::string description;
};

const std::vector<Section>& sections() {
  static const std::vector<Section> s{
      {"line", {}, "The cell."},
      {"camera", {"sim", "file", "aravis", "v4l2"}, "Where frames come from (`cell cameras` lists the live ones)."},
      {"calibration", {}, "How image pixels map to belt millimetres."},
      {"recipes", {}, "The product recipes."},
      {"zone", {}, "Where on the belt parts are inspected."},
      {"reject", {}, "The reject arm."},
      {"reject_output", {"sim", "gpio", "modbus_coil", "none"}, "The reject arm's output."},
      {"confirm_input", {"sim", "gpio", "modbus_input", "none"}, "The reject confirmation sensor."},
      {"encoder", {"sim", "quadrature", "modbus_counter", "configured_speed", "recorded"},
       "Belt travel (recorded: the footage's sidecar, camera kind file)."},
      {"head", {"none", "sim", "pelco_d", "maestro", "pwm"},
       "The pan/tilt head whose camera follows accepted parts downstream (docs/pan-tilt.md)."},
      {"part_sensor", {"none", "sim", "gpio", "modbus_input"},
       "head.arrangement inspection_on_head: the sensor upstream of the view that tells the head when the next part "
       "enters (none: no sensor; on the simulated line the simulator's truth stands in for one)."},
      {"plc", {}, "The PLC's Modbus TCP server (docs/modbus-register-map.md)."},
      {"control", {}, "The operator's control socket."},
      {"records", {}, "The records: every verdict and the counters, durable before they are published; pictures and clips of rejects (docs/records.md)."},
      {"hmi", {}, "The web HMI and /metrics (docs/hmi.md)."},
      {"mqtt", {}, "Verdicts and counters to the plant's MQTT broker (docs/mqtt.md)."},
      {"loop", {}, "The frame loop's timing."},
      {"sim", {}, "What the simulated line carries (camera kind sim)."},
  };
  return s;
}

const Section* find_section(const std::string& name) {
  for (const Section& s : sections())
    if (s.name == name) return &s;
  return nullptr;
}

std::vector<Key> declare_keys() {
  std::vector<Key> k;
  const Kinds all;
  // line
  k.push_back(text("line", "name", all, 64, "The cell's name, in logs and records.", [](auto& c) -> auto& { return c.name; }));
  // camera
  k.push_back(integral("camera", "width_px", {"sim", "aravis"}, "px", 64, 8192,
                       "Image width (sim: rendered; aravis: the region of interest).",
                       [](auto& c) -> auto& { return c.width_px; }));
  k.push_back(integral("camera", "height_px", {"sim", "aravis"}, "px", 64, 8192, "Image height.",
                       [](auto& c) -> auto& { return c.height_px; }));
  k.push_back(number("camera", "frame_rate_hz", all, "Hz", 0, 1000,
                     "Frames per second. 0: sim, the lowest that gives every part four whole views (at least "
                     "10 Hz); file, the sidecar's times, else the video's own rate; aravis, 30; v4l2, the device's.",
                     [](auto& c) -> auto& { return c.frame_rate_hz; }));
  k.push_back(number("camera", "timeout_ms", {"sim", "aravis", "v4l2"}, "ms", 0, 60000,
                     "No complete frame for this long is a camera fault: the safe state (the frame watchdog); "
                     "0: three frame periods. Under a hardware trigger, set it above the longest gap between triggers.",
                     [](auto& c) -> auto& { return c.frame_timeout_ms; }));
  k.push_back(path("camera", "path", {"file"},
                   "Footage: a video file (FFV1 in MKV/AVI), an image pattern (frames/%06d.png), a folder of "
                   "images, or a folder written by `cell run --record`.",
                   [](auto& c) -> auto& { return c.camera_config.file.path; }));
  k.push_back(path("camera", "sidecar", {"file"},
                   "The footage's JSON-lines sidecar (frame index, exposure time, belt travel: docs/line.md).",
                   [](auto& c) -> auto& { return c.camera_config.file.sidecar; },
                   "a recording's frames.jsonl, or X.jsonl beside a video X.mkv, when it exists"));
  k.push_back(text("camera", "id", {"aravis"}, 128, "The camera's Aravis id, as `cell cameras` lists it.",
                   [](auto& c) -> auto& { return c.camera_config.aravis.device_id; }, "the first camera found"));
  k.push_back(text("camera", "pixel_format", {"aravis"}, 32,
                   "Mono8; Mono10/12/14/16, packed or not; Bayer RG/GR/GB/BG 8/10/12: converted to 8-bit gray.",
                   [](auto& c) -> auto& { return c.camera_config.aravis.pixel_format; }));
  k.push_back(integral("camera", "offset_x_px", {"aravis"}, "px", 0, 8192, "Region of interest on the sensor, left.",
                       [](auto& c) -> auto& { return c.camera_config.aravis.offset_x; }));
  k.push_back(integral("camera", "offset_y_px", {"aravis"}, "px", 0, 8192, "Region of interest on the sensor, top.",
                       [](auto& c) -> auto& { return c.camera_config.aravis.offset_y; }));
  k.push_back(number("camera", "exposure_us", {"aravis"}, "us", 1, 1e7, "Exposure time.",
                     [](auto& c) -> auto& { return c.camera_config.aravis.exposure_time_us; }));
  k.push_back(number("camera", "gain_db", {"aravis"}, "dB", 0, 48, "Analog gain.",
                     [](auto& c) -> auto& { return c.camera_config.aravis.gain_db; }));
  k.push_back(choice("camera", "trigger", {"aravis"}, {"free_running", "software", "hardware"},
                     "free_running at frame_rate_hz, one frame per software trigger, or per edge on trigger_source.",
                     [](auto& c) -> auto& { return c.camera_config.aravis.trigger; }));
  k.push_back(text("camera", "trigger_source", {"aravis"}, 32, "The hardware trigger's input (GenICam TriggerSource).",
                   [](auto& c) -> auto& { return c.camera_config.aravis.trigger_source; }));
  k.push_back(integral("camera", "buffers", {"aravis"}, "", 2, 256, "Stream buffers: frames Aravis holds while the loop is late.",
                       [](auto& c) -> auto& { return c.camera_config.aravis.buffer_count; }));
  k.push_back(choice("camera", "timestamps", {"aravis"}, {"receive", "device"},
                     "A frame's time: when its first packet arrived, or the camera's own clock mapped onto the host's.",
                     [](auto& c) -> auto& { return c.camera_config.aravis.timestamp_source; }));
  k.push_back(millis("camera", "receive_latency_ms", {"aravis"}, 0, 1000,
                     "Exposure end to the frame's first packet (readout and transfer), measured once.",
                     [](auto& c) -> auto& { return c.camera_config.aravis.receive_latency; }));
  k.push_back(integral("camera", "socket_buffer_bytes", {"aravis"}, "bytes", 0, 1 << 30,
                       "The GigE stream socket's receive buffer; 0: 8 frames (the kernel caps it at net.core.rmem_max).",
                       [](auto& c) -> auto& { return c.camera_config.aravis.socket_buffer_bytes; }));
  k.push_back(integral("camera", "packet_size_bytes", {"aravis"}, "bytes", 0, 65536,
                       "GVSP packet size; 0: what Aravis negotiates (keep it within the path's MTU).",
                       [](auto& c) -> auto& { return c.camera_config.aravis.packet_size_bytes; }));
  k.push_back(boolean("camera", "packet_resend", {"aravis"}, "Ask the camera to resend missing packets.",
                      [](auto& c) -> auto& { return c.camera_config.aravis.packet_resend; }));
  k.push_back(choice("camera", "packet_socket", {"aravis"}, {"auto", "true", "false"},
                     "GigE: how the stream is read. true: Aravis's AF_PACKET ring where allowed (root, CAP_NET_RAW), "
                     "which holds a frame smaller than 2 MiB up to 5 ms; false: a UDP socket, no such wait, packets "
                     "lost once its buffer is full; auto: the socket where net.core.rmem_max lets its buffer hold "
                     "3 frames, else the ring.",
                     [](auto& c) -> auto& { return c.camera_config.aravis.packet_socket; }));
  k.push_back(text("camera", "device", {"v4l2"}, 256, "The V4L2 device: /dev/videoN or its index N.",
                   [](auto& c) -> auto& { return c.camera_config.v4l2.device; }));
  k.push_back(boolean("camera", "reconnect", {"aravis", "v4l2"},
                      "Reopen a camera that stopped, with backoff, while the cell stays in its safe state.",
                      [](auto& c) -> auto& { return c.camera_config.reconnect; }));
  // calibration
  k.push_back(path("calibration", "file", all,
                   "A calibration file written by `cell calibrate` (docs/calibration.md): belt frame, lens, arm.",
                   [](auto& c) -> auto& { return c.calibration_file; }, "none: the ideal frame below"));
  k.push_back(number("calibration", "px_per_mm", all, "px/mm", 0.1, 100,
                     "Scale of the ideal frame, without a file (sim: also the simulated camera's true scale).",
                     [](auto& c) -> auto& { return c.px_per_mm; }));
  k.push_back(optional_number("calibration", "axis_x_px", all, "px", -1e5, 1e5, "The optical axis in the image, x.",
                              "the image centre", [](auto& c) -> auto& { return c.axis_x_px; }));
  k.push_back(optional_number("calibration", "axis_y_px", all, "px", -1e5, 1e5, "The optical axis in the image, y.",
                              "the image centre", [](auto& c) -> auto& { return c.axis_y_px; }));
  // recipes
  k.push_back(path("recipes", "library", all, "The recipe library: a folder of recipe folders.",
                   [](auto& c) -> auto& { return c.recipe_library; }));
  k.push_back(text("recipes", "active", all, 32, "The recipe the cell starts with, by name or number.",
                   [](auto& c) -> auto& { return c.active_recipe; }, "sim: each product's recipe; else required"));
  // zone
  k.push_back(optional_number("zone", "trigger_x_mm", all, "mm", -1e4, 1e4,
                              "A part is inspected on its first whole view with its centre downstream of this line.",
                              "half way from where the largest part is first whole in view to the optical axis",
                              [](auto& c) -> auto& { return c.trigger_x_mm; }));
  k.push_back(optional_number("zone", "exit_x_mm", all, "mm", -1e4, 1e4,
                              "A part whose centre passes this line has left the view.", "the view's downstream edge",
                              [](auto& c) -> auto& { return c.exit_x_mm; }));
  // reject
  k.push_back(number("reject", "arm_x_mm", all, "mm", 1, 1e5, "The arm, downstream of the optical axis (a calibration's reject section replaces it).",
                     [](auto& c) -> auto& { return c.arm_x_mm; }));
  k.push_back(number("reject", "latency_ms", all, "ms", 0, 1000, "The arm's command-to-strike latency: pulses go out early by it.",
                     [](auto& c) -> auto& { return c.arm_latency_ms; }));
  k.push_back(number("reject", "strike_tolerance_mm", all, "mm", 0.01, 100,
                     "How far from the part's edge a strike may land. A pulse so late that the belt moved "
                     "more than this less reject.aim_budget_mm is a timing fault; the simulator counts a "
                     "strike further from the edge as missed.",
                     [](auto& c) -> auto& { return c.strike_tolerance_mm; }));
  k.push_back(number("reject", "aim_budget_mm", all, "mm", 0, 100,
                     "The aim's own worst error: how far from the part's edge the measured leading edge may be "
                     "(measure it on the line: `cell run --truth`, reject_error_max_mm). A pulse's lateness may "
                     "move the strike by the rest of reject.strike_tolerance_mm; later is a timing fault, so no "
                     "strike leaves the tolerance unseen. Less than reject.strike_tolerance_mm.",
                     [](auto& c) -> auto& { return c.aim_budget_mm; }));
  // reject_output
  const std::string ro = "reject_output", ci = "confirm_input", en = "encoder";
  k.push_back(number(ro, "pulse_ms", all, "ms", 1, 1000, "How long the output is held at its reject level for one reject.",
                     [](auto& c) -> auto& { return c.field_io.pulse_ms; }));
  k.push_back(choice(ro, "energise_to", {"gpio", "modbus_coil"}, {"reject", "pass"},
                     "reject: energised only for a pulse (a dead cell passes every part); pass: a gate held energised "
                     "while the cell runs and dropped for a pulse (a dead cell or a cut cable rejects every part).",
                     [](auto& c) -> auto& { return c.field_io.energise; }));
  k.push_back(text(ro, "chip", {"gpio"}, 64, "The GPIO chip: name, path, label or number.",
                   [](auto& c) -> auto& { return c.field_io.reject_gpio.chip; }));
  k.push_back(integral(ro, "line", {"gpio"}, "", 0, 4095,
                       "The output line; wire it so that its default level (the process gone) de-energises the output.",
                       [](auto& c) -> auto& { return c.field_io.reject_gpio.line; }));
  k.push_back(boolean(ro, "active_low", {"gpio"}, "The electrical level that energises the output is low.",
                      [](auto& c) -> auto& { return c.field_io.reject_gpio.active_low; }));
  add_link_keys(k, ro, "modbus_coil", [](auto& c) -> auto& { return c.field_io.reject_coil.link; });
  k.push_back(integral(ro, "address", {"modbus_coil"}, "", 0, 65535, "The coil, 0-based.",
                       [](auto& c) -> auto& { return c.field_io.reject_coil.coil; }));
  k.push_back(boolean(ro, "active_value", {"modbus_coil"}, "The coil value that energises the output.",
                      [](auto& c) -> auto& { return c.field_io.reject_coil.active_value; }));
  // confirm_input
  k.push_back(number(ci, "window_ms", {"sim", "gpio", "modbus_input"}, "ms", 1, 10000,
                     "A pulse with no confirmation this long after it latches the confirm fault.",
                     [](auto& c) -> auto& { return c.field_io.confirm_window_ms; }));
  k.push_back(text(ci, "chip", {"gpio"}, 64, "The GPIO chip.", [](auto& c) -> auto& { return c.field_io.confirm_gpio.chip; }));
  k.push_back(integral(ci, "line", {"gpio"}, "", 0, 4095, "The sensor's input line (edges).",
                       [](auto& c) -> auto& { return c.field_io.confirm_gpio.line; }));
  k.push_back(boolean(ci, "active_low", {"gpio"}, "The sensor's active level is low.",
                      [](auto& c) -> auto& { return c.field_io.confirm_gpio.active_low; }));
  add_link_keys(k, ci, "modbus_input", [](auto& c) -> auto& { return c.field_io.confirm_modbus.link; });
  k.push_back(integral(ci, "address", {"modbus_input"}, "", 0, 65535, "The discrete input (function 02), 0-based.",
                       [](auto& c) -> auto& { return c.field_io.confirm_modbus.address; }));
  k.push_back(boolean(ci, "active_value", {"modbus_input"}, "The input value that means the arm struck.",
                      [](auto& c) -> auto& { return c.field_io.confirm_modbus.active_value; }));
  // encoder
  k.push_back(text(en, "chip", {"quadrature"}, 64, "The GPIO chip.", [](auto& c) -> auto& { return c.field_io.quadrature.chip; }));
  k.push_back(integral(en, "line_a", {"quadrature"}, "", 0, 4095, "Channel A.", [](auto& c) -> auto& { return c.field_io.quadrature.line_a; }));
  k.push_back(integral(en, "line_b", {"quadrature"}, "", 0, 4095, "Channel B.", [](auto& c) -> auto& { return c.field_io.quadrature.line_b; }));
  // One scale and one window for either encoder, shown from the kind in use.
  k.push_back({en, "mm_per_count", {"quadrature", "modbus_counter"}, Type::number, "mm", 1e-6, 1000, "",
               "Belt travel per count (quadrature: x4 decoding).",
               [](LineConfig& c, const Entry& e) { c.field_io.quadrature.mm_per_count = c.field_io.counter.mm_per_count = num(e); },
               [](const LineConfig& c) {
                 return num_text(c.field_io.encoder == EncoderKind::modbus_counter ? c.field_io.counter.mm_per_count
                                                                                   : c.field_io.quadrature.mm_per_count);
               }, ""});
  k.push_back({en, "speed_window_ms", {"quadrature", "modbus_counter"}, Type::number, "ms", 1, 10000, "",
               "The speed estimate's window.",
               [](LineConfig& c, const Entry& e) {
                 c.field_io.quadrature.speed_window_ns = c.field_io.counter.speed_window_ns = plc_io::ns_from_ms(num(e));
               },
               [](const LineConfig& c) {
                 return num_text(plc_io::ms_from_ns(c.field_io.encoder == EncoderKind::modbus_counter
                                                        ? c.field_io.counter.speed_window_ns
                                                        : c.field_io.quadrature.speed_window_ns));
               }, ""});
  add_link_keys(k, en, "modbus_counter", [](auto& c) -> auto& { return c.field_io.counter.link; });
  k.push_back(integral(en, "address", {"modbus_counter"}, "", 0, 65535, "The counter register, 0-based.",
                       [](auto& c) -> auto& { return c.field_io.counter.address; }));
  k.push_back(boolean(en, "input_registers", {"modbus_counter"}, "An input register (function 04), not a holding one.",
                      [](auto& c) -> auto& { return c.field_io.counter.input_registers; }));
  k.push_back(integral(en, "bits", {"modbus_counter"}, "", 16, 32, "16: one register; 32: two.",
                       [](auto& c) -> auto& { return c.field_io.counter.bits; }));
  k.push_back(choice(en, "word_order", {"modbus_counter"}, {"high_first", "low_first"}, "A 32-bit counter's word order.",
                     [](auto& c) -> auto& { return c.field_io.counter.word_order; }));
  k.push_back(number(en, "speed_mm_s", {"configured_speed"}, "mm/s", 0, 10000,
                     "The belt's speed without an encoder (travel = speed x time); the PLC may set it (holding 3-4).",
                     [](auto& c) -> auto& { return c.field_io.configured_speed_mm_s; }));
  add_head_keys(k);
  // part_sensor
  const std::string ps = "part_sensor";
  k.push_back(number(ps, "upstream_mm", {"sim", "gpio", "modbus_input"}, "mm", 1, 10000,
                     "How far upstream of the inspection camera's view (at home) the sensor sees a part's leading "
                     "edge: the part enters the view when the belt has moved this much more.",
                     [](auto& c) -> auto& { return c.field_io.part_sensor_upstream_mm; }));
  k.push_back(text(ps, "chip", {"gpio"}, 64, "The GPIO chip.", [](auto& c) -> auto& { return c.field_io.part_sensor_gpio.chip; }));
  k.push_back(integral(ps, "line", {"gpio"}, "", 0, 4095, "The sensor's input line (edges).",
                       [](auto& c) -> auto& { return c.field_io.part_sensor_gpio.line; }));
  k.push_back(boolean(ps, "active_low", {"gpio"}, "The sensor's active level (a part in its beam) is low.",
                      [](auto& c) -> auto& { return c.field_io.part_sensor_gpio.active_low; }));
  add_link_keys(k, ps, "modbus_input", [](auto& c) -> auto& { return c.field_io.part_sensor_modbus.link; });
  k.push_back(integral(ps, "address", {"modbus_input"}, "", 0, 65535, "The discrete input (function 02), 0-based.",
                       [](auto& c) -> auto& { return c.field_io.part_sensor_modbus.address; }));
  k.push_back(boolean(ps, "active_value", {"modbus_input"}, "The input value that means a part is in the beam.",
                      [](auto& c) -> auto& { return c.field_io.part_sensor_modbus.active_value; }));
  // plc
  k.push_back(boolean("plc", "enabled", all, "Serve the PLC's register map.", [](auto& c) -> auto& { return c.plc; }));
  k.push_back(text("plc", "bind", all, 64, "The address the server binds (a real line: the PLC network's interface).",
                   [](auto& c) -> auto& { return c.plc_server.bind_address; }));
  k.push_back(integral("plc", "port", all, "", 0, 65535, "TCP port (a real line: 502; 0: any free, printed on stderr).",
                       [](auto& c) -> auto& { return c.plc_server.port; }));
  k.push_back(integral("plc", "unit_id", all, "", 0, 255, "The unit id the cell answers.",
                       [](auto& c) -> auto& { return c.plc_server.map.unit_id; }));
  k.push_back(choice("plc", "word_order", all, {"high_first", "low_first"}, "Order of a 32-bit value's two registers.",
                     [](auto& c) -> auto& { return c.plc_server.map.word_order; }));
  k.push_back(millis("plc", "watchdog_ms", all, 0, 600000,
                     "Safe state when the PLC's heartbeat (holding 2) stops this long; 0: off.",
                     [](auto& c) -> auto& { return c.plc_server.map.plc_watchdog_ns; }));
  k.push_back(choice("plc", "writes", all, {"allow_list", "any", "none"},
                     "Who may write: the allow list (empty: every client of a loopback bind; a bind to any other "
                     "address needs the list), any host that reaches the port (say it explicitly), or none (read-only).",
                     [](auto& c) -> auto& { return c.plc_server.writes; }));
  k.push_back(list("plc", "allow", all, "IPv4 addresses", "The addresses that may write (writes: allow_list).",
                   [](auto& c) -> auto& { return c.plc_server.write_allow_list; }));
  k.push_back(integral("plc", "max_connections_per_address", all, "", 1, 256,
                       "Connections one address may hold: fast pollers cannot push the PLC out.",
                       [](auto& c) -> auto& { return c.plc_server.max_connections_per_address; }));
  k.push_back(integral("plc", "reserved_for_allow_list", all, "", 0, 256, "Connection slots only allow-listed addresses may take.",
                       [](auto& c) -> auto& { return c.plc_server.reserved_for_allow_list; }));
  k.push_back({"plc", "max_belt_speed_mm_s", {}, Type::number, "mm/s", 0.001, 1e5, "",
               "The fastest belt speed the PLC may set (holding 3-4); anything else is refused with exception 03.",
               [](LineConfig& c, const Entry& e) { c.plc_server.map.max_belt_speed_mm_s = static_cast<float>(num(e)); },
               [](const LineConfig& c) { return num_text(c.plc_server.map.max_belt_speed_mm_s); }, ""});
  k.push_back(integral("plc", "max_connections", all, "", 1, 256, "Connections served at once.",
                       [](auto& c) -> auto& { return c.plc_server.max_connections; }));
  k.push_back(number("plc", "recipe_change_interval_ms", all, "ms", 0, 60000,
                     "The PLC's recipe changes are prepared off the frame loop, at most one this often; a newer "
                     "request replaces one still waiting.",
                     [](auto& c) -> auto& { return c.recipe_change_interval_ms; }));
  // control, records
  k.push_back(path("control", "socket", all, "The operator's Unix control socket (`cell recipe switch --control`).",
                   [](auto& c) -> auto& { return c.control_socket; }, "none"));
  const std::string rec = "records";
  k.push_back(path(rec, "db", all, "The SQLite event store: every verdict, durable before it is published.",
                   [](auto& c) -> auto& { return c.records.db; }, "none"));
  k.push_back(list(rec, "shifts", all, "local times HH:MM, ascending",
                   "When each shift starts (the counters are kept per shift); the last runs past midnight.",
                   [](auto& c) -> auto& { return c.records.shifts; }));
  k.push_back(boolean(rec, "pictures", all, "A JPEG of every reject (and sampled accepts) and clips around rejects and faults.",
                      [](auto& c) -> auto& { return c.records.pictures; }));
  k.push_back(path(rec, "pictures_folder", all, "Where the pictures and clips go.",
                   [](auto& c) -> auto& { return c.records.pictures_folder; }, "the db's path without its extension, plus -pictures"));
  k.push_back(integral(rec, "accepted_picture_every", all, "", 0, 1000000, "Every Nth accepted part gets a picture too; 0: none.",
                       [](auto& c) -> auto& { return c.records.accepted_picture_every; }));
  k.push_back(number(rec, "clip_before_s", all, "s", 0, 30, "A clip starts this long before a reject or fault (0 and clip_after_s 0: no clips).",
                     [](auto& c) -> auto& { return c.records.clip_before_s; }));
  k.push_back(number(rec, "clip_after_s", all, "s", 0, 30, "... and ends this long after the last event it covers.",
                     [](auto& c) -> auto& { return c.records.clip_after_s; }));
  k.push_back(number(rec, "clip_max_s", all, "s", 1, 600, "A clip that events keep extending is cut at this length.",
                     [](auto& c) -> auto& { return c.records.clip_max_s; }));
  k.push_back(number(rec, "picture_budget_mb", all, "MiB", 1, 1e7, "Pictures and clips together; past it the oldest are removed.",
                     [](auto& c) -> auto& { return c.records.picture_budget_mb; }));
  k.push_back(integral(rec, "keep_last_rejects", all, "", 0, 1000000, "The pictures and clips of this many latest rejects are never removed.",
                       [](auto& c) -> auto& { return c.records.keep_last_rejects; }));
  k.push_back(number(rec, "min_free_disk_mb", all, "MiB", 0, 1e7,
                     "Below this free space pictures are dropped (counted), so the records keep room.",
                     [](auto& c) -> auto& { return c.records.min_free_disk_mb; }));
  k.push_back(integral(rec, "jpeg_quality", all, "", 10, 100, "JPEG quality of pictures and clip frames.",
                       [](auto& c) -> auto& { return c.records.jpeg_quality; }));
  // hmi
  k.push_back(boolean("hmi", "enabled", all, "Serve the web HMI and /metrics.", [](auto& c) -> auto& { return c.hmi; }));
  k.push_back(text("hmi", "bind", all, 253, "The address the HMI listens on (0.0.0.0: every interface).",
                   [](auto& c) -> auto& { return c.web.bind_address; }));
  k.push_back(integral("hmi", "port", all, "", 0, 65535, "Its TCP port; 0: any free one (printed on stderr).",
                       [](auto& c) -> auto& { return c.web.port; }));
  k.push_back(integral("hmi", "threads", all, "", 1, 64, "Server threads (a browser holds one while its connection is open).",
                       [](auto& c) -> auto& { return c.web.threads; }));
  k.push_back(text("hmi", "token_salt", all, 128, "The salt the tokens are hashed with (`cell hmi hash-token`).",
                   [](auto& c) -> auto& { return c.web.tokens.salt; }, "none"));
  k.push_back(text("hmi", "operator_token_sha256", all, 64, "SHA-256 of salt + the operator's token, hex: may switch "
                   "recipes and reset counters. None: nobody may.", [](auto& c) -> auto& { return c.web.tokens.operator_sha256; }, "none"));
  k.push_back(text("hmi", "maintenance_token_sha256", all, 64, "The same for maintenance.",
                   [](auto& c) -> auto& { return c.web.tokens.maintenance_sha256; }, "none"));
  k.push_back(integral("hmi", "frame_interval_ms", all, "ms", 20, 10000,
                       "The loop copies a frame for the live view at most this often.",
                       [](auto& c) -> auto& { return c.hmi_frame_interval_ms; }));
  // mqtt
  k.push_back(boolean("mqtt", "enabled", all, "Publish to the broker.", [](auto& c) -> auto& { return c.mqtt; }));
  k.push_back(text("mqtt", "host", all, 253, "The broker.", [](auto& c) -> auto& { return c.mqtt_config.host; }));
  k.push_back(integral("mqtt", "port", all, "", 1, 65535, "Its port.", [](auto& c) -> auto& { return c.mqtt_config.port; }));
  k.push_back(text("mqtt", "client_id", all, 128, "The MQTT client id.", [](auto& c) -> auto& { return c.mqtt_config.client_id; },
                   "cell-LINE-CELL"));
  k.push_back(text("mqtt", "topic_prefix", all, 64, "Topics are PREFIX/LINE/CELL/{verdict,counters,status}.",
                   [](auto& c) -> auto& { return c.mqtt_config.topic_prefix; }));
  k.push_back(text("mqtt", "line", all, 64, "The plant's name of the line (the cell's is line.name).",
                   [](auto& c) -> auto& { return c.mqtt_config.line; }));
  k.push_back(integral("mqtt", "keepalive_s", all, "s", 5, 3600, "MQTT keep-alive.",
                       [](auto& c) -> auto& { return c.mqtt_config.keepalive_s; }));
  k.push_back(path("mqtt", "queue_dir", all, "The folder of the file-backed queue (survives outages and restarts).",
                   [](auto& c) -> auto& { return c.mqtt_config.queue_dir; }));
  k.push_back({"mqtt", "queue_max_mb", {}, Type::number, "MiB", 1, 100000, "",
               "Past this the oldest queued messages are dropped (a broker gone for days must not fill the disk).",
               [](LineConfig& c, const Entry& e) { c.mqtt_config.queue_max_bytes = static_cast<std::uint64_t>(num(e) * 1048576.0); },
               [](const LineConfig& c) { return num_text(static_cast<double>(c.mqtt_config.queue_max_bytes) / 1048576.0); }, ""});
  k.push_back(number("mqtt", "counters_interval_s", all, "s", 0.1, 3600, "The counters are published at most this often.",
                     [](auto& c) -> auto& { return c.mqtt_config.counters_interval_s; }));
  // loop
  k.push_back(choice("loop", "clock", all, {"auto", "virtual", "wall"},
                     "virtual: as fast as the CPU allows (sim, file); wall: real time; auto: wall for live cameras.",
                     [](auto& c) -> auto& { return c.clock; }));
  k.push_back(integral("loop", "cpu", all, "", -1, 4095, "Pin the frame loop to this CPU; -1: unpinned.",
                       [](auto& c) -> auto& { return c.cpu; }));
  k.push_back(integral("loop", "realtime_priority", all, "", 0, 79,
                       "Real time: run the frame loop and the camera's thread at this SCHED_FIFO priority, below the "
                       "actuation thread's 80, so a busy process at normal priority cannot hold a frame back; needs "
                       "CAP_SYS_NICE (else the run stops with the reason). 0: normal priority.",
                       [](auto& c) -> auto& { return c.realtime_priority; }));
  k.push_back(number("loop", "max_frame_lag_ms", all, "ms", 0, 60000,
                     "A frame processed later than this after its exposure is a timing fault; 0: three frame periods.",
                     [](auto& c) -> auto& { return c.max_frame_lag_ms; }));
  k.push_back(number("loop", "linger_s", all, "s", 0, 3600,
                     "Keep serving the PLC and the control socket this long after a finite run.",
                     [](auto& c) -> auto& { return c.linger_s; }));
  // sim
  k.push_back(list("sim", "products", all, "can, gear", "Products run in turn, each with its recipe.",
                   [](auto& c) -> auto& { return c.sim.products; }));
  k.push_back(text("sim", "can_recipe", all, 32, "The recipe the cans are judged by.", [](auto& c) -> auto& { return c.sim.can_recipe; }));
  k.push_back(text("sim", "gear_recipe", all, 32, "The recipe the gears are judged by.", [](auto& c) -> auto& { return c.sim.gear_recipe; }));
  k.push_back(integral("sim", "parts", all, "", 1, 10000000, "Parts per product.", [](auto& c) -> auto& { return c.sim.parts; }));
  k.push_back(number("sim", "speed_mm_s", all, "mm/s", 1, 5000, "Belt speed (the seed's line: 40).",
                     [](auto& c) -> auto& { return c.sim.speed_mm_s; }));
  k.push_back(number("sim", "defect_rate", all, "", 0, 1, "Fraction of defective parts.",
                     [](auto& c) -> auto& { return c.sim.defect_rate; }));
  k.push_back(integral("sim", "seed", all, "", 0, 1e15, "Random seed: the same seed gives the same run; product i runs with seed + i.",
                       [](auto& c) -> auto& { return c.sim.seed; }));
  k.push_back(number("sim", "noise_sigma", all, "gray levels", 0, 30, "Sensor noise.",
                     [](auto& c) -> auto& { return c.sim.noise_sigma; }));
  k.push_back(boolean("sim", "motion_blur", all, "Blur each frame by belt speed x exposure.",
                      [](auto& c) -> auto& { return c.sim.motion_blur; }));
  k.push_back(number("sim", "exposure_us", all, "us", 1, 1e6, "Exposure time (the motion blur's length).",
                     [](auto& c) -> auto& { return c.sim.exposure_us; }));
  k.push_back(number("sim", "arm_latency_ms", all, "ms", 0, 1000, "The simulated arm's true latency.",
                     [](auto& c) -> auto& { return c.sim.arm_latency_ms; }));
  k.push_back(number("sim", "gap_min_mm", all, "mm", 0, 10000, "Free belt between consecutive parts: the least.",
                     [](auto& c) -> auto& { return c.sim.gap_min_mm; }));
  k.push_back(number("sim", "gap_max_mm", all, "mm", 0, 10000,
                     "The most (each gap is drawn evenly between the two; a sparse belt leaves the head time to follow).",
                     [](auto& c) -> auto& { return c.sim.gap_max_mm; }));
  k.push_back(integral("sim", "rounds", all, "", 0, 1000000,
                       "The products run this many times over, each round with new seeds; 0: until stopped (a service).",
                       [](auto& c) -> auto& { return c.sim.rounds; }));
  return k;
}

const std::vector<Key>& keys() {
  static const std::vector<Key> k = declare_keys();
  return k;
}

std::string joined(const std::vector<std::string>& v, const char* sep) {
  std::string out;
  for (const auto& x : v) out += (out.empty() ? "" : sep) + x;
  return out;
}

std::string expectation(const Key& k) {
  switch (k.type) {
    case Type::number: return fmt::format("a number in [{}, {}]", num_text(k.lo), num_text(k.hi));
    case Type::integer: return fmt::format("an integer in [{}, {}]", num_text(k.lo), num_text(k.hi));
    case Type::boolean: return "true or false";
    case Type::text: return fmt::format("a string of 1 to {} characters", num_text(k.hi));
    case Type::choice: {
      std::string c = k.choices;
      std::replace(c.begin(), c.end(), '|', ' ');
      std::istringstream in(c);
      std::vector<std::string> names{std::istream_iterator<std::string>(in), {}};
      return "one of " + joined(names, ", ");
    }
    case Type::path: return "a path";
    case Type::list: return "a list of " + k.choices;
  }
  return "";
}

bool valid(const Key& k, const Entry& e) {
  if (k.type == Type::list) return e.kind == Kind::sequence && e.items.size() <= 64;
  if (e.kind != Kind::scalar) return false;
  switch (k.type) {
    case Type::number: {
      const auto v = safe_input::to_double(e);
      return v && *v >= k.lo && *v <= k.hi;
    }
    case Type::integer: {
      const auto v = safe_input::to_int(e);
      return v && static_cast<double>(*v) >= k.lo && static_cast<double>(*v) <= k.hi;
    }
    case Type::boolean: return safe_input::to_bool(e).has_value();
    case Type::text: return !e.text.empty() && static_cast<double>(e.text.size()) <= k.hi;
    case Type::choice: return ("|" + k.choices + "|").find("|" + e.text + "|") != std::string::npos && !e.text.empty();
    case Type::path: return !e.text.empty() && e.text.size() <= 4096;
    case Type::list: break;
  }
  return false;
}

// Reads the sections `only` (all when empty) of one file into `out`.
class Loader {
 public:
  Loader(std::filesystem::path file, const safe_input::Document& doc, std::set<std::string> only)
      : file_(std::move(file)), doc_(doc), only_(std::move(only)) {}

  std::optional<InputError> run(LineConfig& out) {
    for (const Entry& e : doc_.entries)
      if (auto err = check_placement(e)) return err;
    for (const Section& s : sections())
      if (auto err = read_kind(s, out)) return err;
    for (const Entry& e : doc_.entries)
      if (auto err = apply(e, out)) return err;
    return std::nullopt;
  }

 private:
  InputError error(const std::string& key, int line, std::string expected, std::string got) const {
    return InputError{file_, key, line, std::move(expected), std::move(got)};
  }

  bool wanted(const std::string& section) const { return only_.empty() || only_.contains(section); }

  std::optional<InputError> check_placement(const Entry& e) const {
    const auto dot = e.key.find('.');
    const std::string top = e.key.substr(0, dot);
    std::vector<std::string> names;
    for (const Section& s : sections())
      if (wanted(s.name)) names.push_back(s.name);
    if (std::find(names.begin(), names.end(), top) == names.end())
      return error(e.key, e.line, "one of the sections " + joined(names, ", "), "an unknown key");
    if (dot == std::string::npos && e.kind != Kind::mapping)
      return error(e.key, e.line, "a mapping of keys", safe_input::describe(e));
    if (dot != std::string::npos && e.key.find('.', dot + 1) != std::string::npos)
      return error(e.key, e.line, "a key of " + top + " (one level)", "a nested mapping");
    return std::nullopt;
  }

  std::optional<InputError> read_kind(const Section& s, LineConfig& out) {
    if (s.kinds.empty()) return std::nullopt;
    kinds_[s.name] = s.kinds.front();
    const Entry* section = doc_.find(s.name);
    if (!section) return std::nullopt;  // absent: the default kind, the simulator's
    const Entry* kind = doc_.find(s.name + ".kind");
    const std::string expected = "one of " + joined(s.kinds, ", ");
    // A section given says which kind it is: its keys mean nothing without it.
    if (!kind) return error(s.name + ".kind", section->line, expected, "nothing");
    const auto it = std::find(s.kinds.begin(), s.kinds.end(), kind->text);
    if (kind->kind != Kind::scalar || it == s.kinds.end()) return error(kind->key, kind->line, expected, safe_input::describe(*kind));
    kinds_[s.name] = kind->text;
    const auto index = static_cast<int>(it - s.kinds.begin());
    if (s.name == "camera") out.camera_config.kind = *camera::camera_kind_from(kind->text);
    if (s.name == "reject_output") out.field_io.reject = static_cast<RejectOutputKind>(index);
    if (s.name == "confirm_input") out.field_io.confirm = static_cast<ConfirmInputKind>(index);
    if (s.name == "encoder") out.field_io.encoder = static_cast<EncoderKind>(index);
    if (s.name == "head") out.head.kind = static_cast<HeadKind>(index);
    if (s.name == "part_sensor") out.field_io.part_sensor = static_cast<PartSensorKind>(index);
    return std::nullopt;
  }

  std::optional<InputError> apply(const Entry& e, LineConfig& out) const {
    const auto dot = e.key.find('.');
    if (dot == std::string::npos) return std::nullopt;
    const std::string section = e.key.substr(0, dot), name = e.key.substr(dot + 1);
    const Section* s = find_section(section);
    if (name == "kind" && !s->kinds.empty()) return std::nullopt;
    const std::string kind = s->kinds.empty() ? "" : kinds_.at(section);
    std::vector<std::string> allowed;
    if (!s->kinds.empty()) allowed.emplace_back("kind");
    for (const Key& k : keys()) {
      if (k.section != section) continue;
      if (!k.kinds.empty() && std::find(k.kinds.begin(), k.kinds.end(), kind) == k.kinds.end()) continue;
      allowed.push_back(k.name);
      if (k.name != name) continue;
      if (!valid(k, e)) return error(e.key, e.line, expectation(k), safe_input::describe(e));
      k.set(out, e);
      return std::nullopt;
    }
    const std::string of = s->kinds.empty() ? section : section + " kind " + kind;
    return error(e.key, e.line, "a key of " + of + ": " + joined(allowed, ", "), "an unknown key");
  }

  std::filesystem::path file_;
  const safe_input::Document& doc_;
  std::set<std::string> only_;
  std::map<std::string, std::string> kinds_;
};

InputError at_key(const std::filesystem::path& file, const safe_input::Document* doc, const std::string& key,
                  std::string expected, std::string got) {
  const Entry* e = doc ? doc->find(key) : nullptr;
  // A scalar is quoted as written; for a list or a mapping the caller says what was wrong in it.
  const bool quote = e != nullptr && e->kind == Kind::scalar;
  return InputError{file, key, e ? e->line : 0, std::move(expected), quote ? safe_input::describe(*e) : std::move(got)};
}

// The devices' own checks (e.g. two encoder lines the same): "key: expected ..." -> the file's key.
std::optional<InputError> check_devices(const std::filesystem::path& file, const safe_input::Document& doc,
                                        const FieldIoConfig& c) {
  std::vector<std::pair<const char*, std::string>> checks;
  if (c.reject == RejectOutputKind::gpio) checks.emplace_back("reject_output", plc_io::validate(c.reject_gpio));
  if (c.reject == RejectOutputKind::modbus_coil) checks.emplace_back("reject_output", plc_io::validate(c.reject_coil));
  if (c.confirm == ConfirmInputKind::gpio) checks.emplace_back("confirm_input", plc_io::validate(c.confirm_gpio));
  if (c.confirm == ConfirmInputKind::modbus_input) checks.emplace_back("confirm_input", plc_io::validate(c.confirm_modbus));
  if (c.encoder == EncoderKind::quadrature) checks.emplace_back("encoder", plc_io::validate(c.quadrature));
  if (c.encoder == EncoderKind::modbus_counter) checks.emplace_back("encoder", plc_io::validate(c.counter));
  if (c.part_sensor == PartSensorKind::gpio) checks.emplace_back("part_sensor", plc_io::validate(c.part_sensor_gpio));
  if (c.part_sensor == PartSensorKind::modbus_input) checks.emplace_back("part_sensor", plc_io::validate(c.part_sensor_modbus));
  for (const auto& [section, why] : checks) {
    if (why.empty()) continue;
    const auto colon = why.find(':');
    std::string expected = why.substr(colon + 1);
    if (expected.rfind(" expected ", 0) == 0) expected = expected.substr(10);
    return at_key(file, &doc, std::string(section) + "." + why.substr(0, colon), expected, "the default");
  }
  return std::nullopt;
}

// A driver's own check ("key: what is wrong", its keys spelled as the driver's struct has them) at
// the line file's key: pan.min_us -> head.pan_min_us, limits.max_speed_deg_s -> head.max_speed_deg_s.
InputError at_driver_key(const std::filesystem::path& file, const safe_input::Document& doc, const std::string& why) {
  const auto colon = why.find(':');
  std::string key = why.substr(0, std::min(colon, why.find('/')));
  if (key.rfind("limits.", 0) == 0) key = key.substr(7);
  if (key == "limits") key = "pan_max_deg";
  std::replace(key.begin(), key.end(), '.', '_');
  return at_key(file, &doc, "head." + key, colon == std::string::npos ? why : why.substr(colon + 2), "");
}

std::optional<InputError> check_head(const std::filesystem::path& file, const safe_input::Document& doc, const LineConfig& c) {
  const HeadConfig& h = c.head;
  if (h.kind == HeadKind::none) return std::nullopt;
  if (h.kind == HeadKind::sim && !c.simulated())
    return at_key(file, &doc, "head.kind", "pelco_d, maestro, pwm or none (the simulated head needs the simulated line)", "sim");
  const plc_io::PanTiltLimits& l = h.aim.limits;
  if (l.pan_min_deg >= l.pan_max_deg) return at_key(file, &doc, "head.pan_max_deg", "above head.pan_min_deg", num_text(l.pan_max_deg));
  if (l.tilt_min_deg >= l.tilt_max_deg) return at_key(file, &doc, "head.tilt_max_deg", "above head.tilt_min_deg", num_text(l.tilt_max_deg));
  if (!l.contains(h.aim.home)) return at_key(file, &doc, "head.home_pan_deg", "a home pose within the head's limits", "");
  std::string why;
  if (h.kind == HeadKind::pelco_d) {
    plc_io::PelcoDConfig d = h.pelco_d;
    d.limits = l;
    why = plc_io::validate(d);
  } else if (h.kind == HeadKind::maestro) {
    plc_io::MaestroConfig d = h.maestro;
    d.limits = l;
    why = plc_io::validate(d);
  } else if (h.kind == HeadKind::pwm) {
    plc_io::PwmServoConfig d = h.pwm;
    d.limits = l;
    why = plc_io::validate(d);
  }
  if (!why.empty()) return at_driver_key(file, doc, why);
  return std::nullopt;
}

// What no single key can say: keys that only make sense together.
std::optional<InputError> check_whole(const std::filesystem::path& file, const safe_input::Document& doc, LineConfig& c) {
  const bool sim_camera = c.simulated();
  if (!sim_camera) {
    for (const Entry& e : doc.entries)
      if (e.key.rfind("sim.", 0) == 0 || e.key == "sim")
        return at_key(file, &doc, e.key, "no sim section: the camera is not the simulator's", "");
    using R = RejectOutputKind;
    if (c.field_io.reject == R::sim) return at_key(file, &doc, "reject_output.kind", "gpio, modbus_coil or none (the simulated arm needs the simulated line)", "sim");
    if (c.field_io.confirm == ConfirmInputKind::sim) return at_key(file, &doc, "confirm_input.kind", "gpio, modbus_input or none (the simulated sensor needs the simulated line)", "sim");
    if (c.field_io.part_sensor == PartSensorKind::sim) return at_key(file, &doc, "part_sensor.kind", "gpio, modbus_input or none (the simulated sensor needs the simulated line)", "sim");
    if (c.field_io.encoder == EncoderKind::sim) return at_key(file, &doc, "encoder.kind", "quadrature, modbus_counter, configured_speed or recorded (the simulated belt needs the simulated line)", "sim");
    if (c.active_recipe.empty()) return at_key(file, &doc, "recipes.active", "the recipe to start with, by name or number", "nothing");
  }
  if (c.field_io.encoder == EncoderKind::recorded && c.camera_config.kind != camera::CameraKind::file)
    return at_key(file, &doc, "encoder.kind", "an encoder of the line (recorded is the footage's belt: camera kind file)", "recorded");
  for (const std::string& p : c.sim.products)
    if (p != "can" && p != "gear") return at_key(file, &doc, "sim.products", "a list of can, gear", "'" + p + "'");
  if (c.sim.products.empty()) return at_key(file, &doc, "sim.products", "at least one of can, gear", "an empty list");
  if (c.aim_budget_mm >= c.strike_tolerance_mm)
    return at_key(file, &doc, "reject.aim_budget_mm", "less than reject.strike_tolerance_mm (" + num_text(c.strike_tolerance_mm) +
                  " mm): the pulse's timing needs some of the tolerance", num_text(c.aim_budget_mm));
  if (c.sim.gap_max_mm < c.sim.gap_min_mm) return at_key(file, &doc, "sim.gap_max_mm", "at least sim.gap_min_mm", num_text(c.sim.gap_max_mm));
  if (c.camera_config.kind == camera::CameraKind::file && c.camera_config.file.path.empty())
    return at_key(file, &doc, "camera.path", "the footage's path", "nothing");
  if (c.camera_config.kind == camera::CameraKind::v4l2 && c.camera_config.v4l2.device.empty())
    return at_key(file, &doc, "camera.device", "a V4L2 device (/dev/videoN or N)", "nothing");
  if (c.plc_server.writes != plc_io::WritePolicy::allow_list && !c.plc_server.write_allow_list.empty())
    return at_key(file, &doc, "plc.writes", "allow_list, since plc.allow is given", "");
  if (c.plc) {
    // The server's own start-up check: e.g. a bind beyond loopback without an allow-list.
    if (const std::string why = plc_io::validate(c.plc_server); !why.empty()) {
      const auto colon = why.find(':');
      const std::string key = why.substr(0, colon);
      if (key == "writes")
        return at_key(file, &doc, "plc.bind", "loopback, or the PLC's address in plc.allow, or plc.writes: any (or none) "
                      "said explicitly", "'" + c.plc_server.bind_address + "' with no allow list: anyone who reaches the "
                      "port could switch the rejects off");
      const std::string dotted = key == "bind_address" ? "plc.bind" : key == "write_allow_list" ? "plc.allow" : "plc." + key;
      std::string expected = why.substr(colon + 2);
      if (expected.rfind("expected ", 0) == 0) expected = expected.substr(9);
      return at_key(file, &doc, dotted, expected, "");
    }
  }
  // The records' own check: "key: expected X, got Y".
  if (const std::string why = services::validate(c.records); !why.empty()) {
    const auto colon = why.find(':'), got_at = why.find(", got ");
    const std::string key = "records." + why.substr(0, colon);
    std::string expected = why.substr(colon + 2, got_at == std::string::npos ? std::string::npos : got_at - colon - 2);
    if (expected.rfind("expected ", 0) == 0) expected = expected.substr(9);
    const Entry* e = doc.find(key);
    return InputError{file, key, e ? e->line : 0, expected, got_at == std::string::npos ? "" : why.substr(got_at + 6)};
  }
  for (const char* key : {"hmi.operator_token_sha256", "hmi.maintenance_token_sha256"}) {
    const std::string& v = std::string(key) == "hmi.operator_token_sha256" ? c.web.tokens.operator_sha256 : c.web.tokens.maintenance_sha256;
    if (!v.empty() && !services::is_sha256_hex(v))
      return at_key(file, &doc, key, "64 hex digits: SHA-256 of hmi.token_salt + the token (`cell hmi hash-token`)", "");
    if (!v.empty() && c.web.tokens.salt.empty())
      return at_key(file, &doc, "hmi.token_salt", "the salt the token hashes were made with", "nothing");
  }
  if (c.trigger_x_mm && c.exit_x_mm && *c.trigger_x_mm >= *c.exit_x_mm)
    return at_key(file, &doc, "zone.exit_x_mm", "a line downstream of zone.trigger_x_mm", num_text(*c.exit_x_mm));
  if (c.exit_x_mm && *c.exit_x_mm >= c.arm_x_mm)
    return at_key(file, &doc, "reject.arm_x_mm", "an arm downstream of the zone's exit", num_text(c.arm_x_mm));
  if (c.field_io.part_sensor != PartSensorKind::none &&
      (c.head.kind == HeadKind::none || c.head.aim.arrangement != tracking::Arrangement::inspection_on_head))
    return at_key(file, &doc, "part_sensor.kind", "none: a part sensor tells only a head carrying the inspection camera "
                  "(head.arrangement inspection_on_head) when to be home", find_section("part_sensor")->kinds[static_cast<std::size_t>(c.field_io.part_sensor)]);
  if (auto e = check_devices(file, doc, c.field_io)) return e;
  if (auto e = check_head(file, doc, c)) return e;
  return std::nullopt;
}

// Relative paths written in a line file are taken from the file's folder, so a line file can be moved
// with what it names; a default (the shipped recipe library) stays relative to where cell runs.
void resolve_paths(const std::filesystem::path& file, const safe_input::Document& doc, LineConfig& c) {
  auto fix = [&](const char* key, std::filesystem::path& p) {
    if (doc.find(key) != nullptr && !p.empty() && p.is_relative()) p = (file.parent_path() / p).lexically_normal();
  };
  fix("calibration.file", c.calibration_file);
  fix("recipes.library", c.recipe_library);
  fix("control.socket", c.control_socket);
  fix("records.db", c.records.db);
  fix("records.pictures_folder", c.records.pictures_folder);
  fix("mqtt.queue_dir", c.mqtt_config.queue_dir);
  for (const auto& [key, value] : {std::pair{"camera.path", &c.camera_config.file.path},
                                   std::pair{"camera.sidecar", &c.camera_config.file.sidecar}}) {
    std::filesystem::path p = *value;
    fix(key, p);
    *value = p.string();
  }
}

}  // namespace

safe_input::Expected<LineConfig, InputError> load_line_file(const std::filesystem::path& file) {
  auto parsed = safe_input::parse_file(file);
  if (const auto* e = std::get_if<safe_input::Error>(&parsed)) return InputError{file, e->key, e->line, e->expected, e->got};
  const auto& doc = std::get<safe_input::Document>(parsed);
  LineConfig c;
  if (auto err = Loader(file, doc, {}).run(c)) return *err;
  resolve_paths(file, doc, c);
  if (auto err = check_whole(file, doc, c)) return *err;
  c.file = file;
  if (!c.calibration_file.empty()) {
    auto cal = calibration::load_calibration(c.calibration_file);
    if (!cal) {
      const Entry* at = doc.find("calibration.file");
      return InputError{file, "calibration.file", at ? at->line : 0, "a calibration file that loads", cal.error().message()};
    }
    c.calibration = cal.value();
  }
  return c;
}

safe_input::Expected<FieldIoConfig, InputError> load_field_io(const std::filesystem::path& file) {
  auto parsed = safe_input::parse_file(file);
  if (const auto* e = std::get_if<safe_input::Error>(&parsed)) return InputError{file, e->key, e->line, e->expected, e->got};
  const auto& doc = std::get<safe_input::Document>(parsed);
  LineConfig c;
  if (auto err = Loader(file, doc, {"reject_output", "confirm_input", "encoder"}).run(c)) return *err;
  if (auto err = check_devices(file, doc, c.field_io)) return *err;
  return c.field_io;
}

std::string to_yaml(const LineConfig& c) {
  std::map<std::string, std::string> kind_of{
      {"camera", camera::to_string(c.camera_config.kind)},
      {"reject_output", sections()[6].kinds[static_cast<std::size_t>(c.field_io.reject)]},
      {"confirm_input", sections()[7].kinds[static_cast<std::size_t>(c.field_io.confirm)]},
      {"encoder", sections()[8].kinds[static_cast<std::size_t>(c.field_io.encoder)]},
      {"head", find_section("head")->kinds[static_cast<std::size_t>(c.head.kind)]},
      {"part_sensor", find_section("part_sensor")->kinds[static_cast<std::size_t>(c.field_io.part_sensor)]},
  };
  std::string out;
  for (const Section& s : sections()) {
    if (s.name == "sim" && !c.simulated()) continue;
    std::string body;
    bool any_value = !s.kinds.empty();
    if (!s.kinds.empty()) body += "  kind: " + kind_of[s.name] + "\n";
    for (const Key& k : keys()) {
      if (k.section != s.name) continue;
      if (!k.kinds.empty() && std::find(k.kinds.begin(), k.kinds.end(), kind_of[s.name]) == k.kinds.end()) continue;
      const std::string v = k.show(c);
      if (v.empty()) {
        body += fmt::format("  # {}: {}\n", k.name, k.default_note.empty() ? "none" : k.default_note);
        continue;
      }
      any_value = true;
      body += fmt::format("  {}: {}\n", k.name, k.type == Type::text && v.find_first_of(":#") != std::string::npos ? "\"" + v + "\"" : v);
    }
    // A section of nothing but defaults left unset is an empty mapping, so the text reads back.
    out += s.name + (any_value ? ":\n" : ": {}\n") + body;
  }
  return out;
}

std::string line_schema_markdown() {
  const LineConfig defaults;
  std::string out = "| key | kinds | type | unit | default | range | meaning |\n|---|---|---|---|---|---|---|\n";
  for (const Section& s : sections()) {
    if (!s.kinds.empty())
      out += fmt::format("| `{}.kind` | | choice | | `{}` | {} | {} |\n", s.name, s.kinds.front(), joined(s.kinds, ", "), s.description);
    for (const Key& k : keys()) {
      if (k.section != s.name) continue;
      const std::string shown = k.show(defaults);
      const std::string def = shown.empty() ? k.default_note : "`" + shown + "`";
      std::string range;
      if (k.type == Type::number || k.type == Type::integer) range = fmt::format("{} .. {}", num_text(k.lo), num_text(k.hi));
      else if (k.type == Type::choice || k.type == Type::list) range = expectation(k);
      const char* type = k.type == Type::number ? "number" : k.type == Type::integer ? "integer" : k.type == Type::boolean ? "boolean"
                         : k.type == Type::choice ? "choice" : k.type == Type::path ? "path" : k.type == Type::list ? "list" : "text";
      out += fmt::format("| `{}` | {} | {} | {} | {} | {} | {} |\n", k.dotted(), joined(k.kinds, ", "), type, k.unit, def,
                         range, k.description);
    }
  }
  return out;
}

}  // namespace cell::app
