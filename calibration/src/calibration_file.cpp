#include "calibration/calibration.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <functional>
#include <optional>
#include <sstream>

#include "safe_input/yaml.hpp"

namespace calibration {
namespace {

namespace fs = std::filesystem;
using safe_input::Entry;
using safe_input::Kind;

enum class T { number, integer, text, texts, numbers };

struct Field {
  const char* key;
  T type;
  double min, max;
  bool required;  // within its section (or at the top level)
  std::function<void(Calibration&, const Entry&)> set;
};

double d(const Entry& e) { return *safe_input::to_double(e); }
int i(const Entry& e) { return static_cast<int>(*safe_input::to_int(e)); }

#define NUMF(sec, name, lo, hi, req) \
  Field{#sec "." #name, T::number, lo, hi, req, [](Calibration& c, const Entry& e) { c.sec.name = d(e); }}
#define INTF(sec, name, lo, hi, req) \
  Field{#sec "." #name, T::integer, lo, hi, req, [](Calibration& c, const Entry& e) { c.sec.name = i(e); }}
// Three required numbers <prefix>x|y|z<suffix> filling a cv::Vec3d member.
#define VECF1(sec, prefix, member, suffix, k, axis, lo, hi)         \
  Field{#sec "." prefix #axis suffix, T::number, lo, hi, true,      \
        [](Calibration& c, const Entry& e) { c.sec.member[k] = d(e); }}
#define VECF(sec, prefix, member, suffix, lo, hi)                                         \
  VECF1(sec, prefix, member, suffix, 0, x, lo, hi), VECF1(sec, prefix, member, suffix, 1, y, lo, hi), \
      VECF1(sec, prefix, member, suffix, 2, z, lo, hi)
#define TXTF(sec, name) \
  Field{#sec "." #name, T::text, 0, 64, false, [](Calibration& c, const Entry& e) { c.sec.name = e.text; }}

const std::vector<Field>& fields() {
  static const std::vector<Field> f{
      Field{"schema_version", T::integer, 1, 1, true, [](Calibration& c, const Entry& e) { c.schema_version = i(e); }},
      Field{"date", T::text, 0, 64, false, [](Calibration& c, const Entry& e) { c.date = e.text; }},
      TXTF(intrinsics, method), TXTF(intrinsics, date),
      INTF(intrinsics, image_width, 1, 20000, true), INTF(intrinsics, image_height, 1, 20000, true),
      NUMF(intrinsics, fx, 1, 1e6, true), NUMF(intrinsics, fy, 1, 1e6, true),
      NUMF(intrinsics, cx, 0, 20000, true), NUMF(intrinsics, cy, 0, 20000, true),
      Field{"intrinsics.k1", T::number, -100, 100, false, [](Calibration& c, const Entry& e) { c.intrinsics.dist[0] = d(e); }},
      Field{"intrinsics.k2", T::number, -1000, 1000, false, [](Calibration& c, const Entry& e) { c.intrinsics.dist[1] = d(e); }},
      Field{"intrinsics.p1", T::number, -1, 1, false, [](Calibration& c, const Entry& e) { c.intrinsics.dist[2] = d(e); }},
      Field{"intrinsics.p2", T::number, -1, 1, false, [](Calibration& c, const Entry& e) { c.intrinsics.dist[3] = d(e); }},
      Field{"intrinsics.k3", T::number, -10000, 10000, false, [](Calibration& c, const Entry& e) { c.intrinsics.dist[4] = d(e); }},
      NUMF(intrinsics, rms_px, 0, kMaxReprojectionRmsPx, true),
      INTF(intrinsics, board_cols, 0, 100, false), INTF(intrinsics, board_rows, 0, 100, false),
      NUMF(intrinsics, square_mm, 0, 1000, false),
      Field{"intrinsics.images", T::texts, 0, 0, false, [](Calibration& c, const Entry& e) {
              c.intrinsics.per_image.resize(e.items.size());
              for (std::size_t k = 0; k < e.items.size(); ++k) c.intrinsics.per_image[k].image = e.items[k];
            }},
      Field{"intrinsics.image_rms_px", T::numbers, 0, 1000, false, [](Calibration&, const Entry&) {}},
      Field{"intrinsics.refused_images", T::texts, 0, 0, false, [](Calibration& c, const Entry& e) { c.intrinsics.refused_images = e.items; }},
      TXTF(belt_frame, method), TXTF(belt_frame, date),
      Field{"belt_frame.px_per_mm", T::number, 0.01, 1000, true, [](Calibration& c, const Entry& e) { c.belt_frame.frame.px_per_mm = d(e); }},
      Field{"belt_frame.axis_x_px", T::number, -1e5, 1e5, true, [](Calibration& c, const Entry& e) { c.belt_frame.frame.axis_x_px = d(e); }},
      Field{"belt_frame.axis_y_px", T::number, -1e5, 1e5, true, [](Calibration& c, const Entry& e) { c.belt_frame.frame.axis_y_px = d(e); }},
      Field{"belt_frame.travel_sign_x", T::integer, -1, 1, true, [](Calibration& c, const Entry& e) { c.belt_frame.frame.travel_sign_x = i(e); }},
      Field{"belt_frame.travel_angle_deg", T::number, -180, 180, false, [](Calibration& c, const Entry& e) { c.belt_frame.frame.travel_angle_deg = d(e); }},
      NUMF(belt_frame, residual_px, 0, kMaxScaleResidualPx, true),
      TXTF(belt, method), TXTF(belt, date),
      NUMF(belt, speed_mm_per_s, 0, 1e5, true), NUMF(belt, mm_per_count, 0, 1000, false),
      NUMF(belt, residual_mm, 0, kMaxBeltSpeedResidualMm, true), INTF(belt, samples, 0, 1e9, false),
      TXTF(reject, method), TXTF(reject, date),
      NUMF(reject, latency_ms, 0, 10000, true), NUMF(reject, jitter_ms, 0, kMaxRejectJitterMs, true),
      NUMF(reject, arm_x_mm, -1e5, 1e5, true), INTF(reject, fires, 0, 1e9, false),
      INTF(reject, missed, 0, 1e9, false),
      TXTF(head, method), TXTF(head, date),
      NUMF(head, fx_px, 1, 1e6, true), NUMF(head, fy_px, 1, 1e6, true),
      NUMF(head, cx_px, 0, 20000, true), NUMF(head, cy_px, 0, 20000, true),
      VECF(head, "pivot_", base.t_mm, "_mm", -1e5, 1e5),
      VECF(head, "base_r", base.rotation_deg, "_deg", -360, 360),
      VECF(head, "mount_r", mount.rotation_deg, "_deg", -360, 360),
      VECF(head, "mount_", mount.t_mm, "_mm", -1e4, 1e4),
      NUMF(head, residual_px, 0, kMaxHeadResidualPx, true), INTF(head, views, 0, 1e9, false),
  };
  return f;
}

#undef NUMF
#undef INTF
#undef TXTF
#undef VECF
#undef VECF1

std::string num(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

std::string range(double lo, double hi) { return "[" + num(lo) + ", " + num(hi) + "]"; }

std::string expectation(const Field& f) {
  const std::string r = range(f.min, f.max);
  switch (f.type) {
    case T::number: return "a number in " + r;
    case T::integer: return "an integer in " + r;
    case T::text: return "a string of at most 64 characters";
    case T::texts: return "a sequence of strings";
    case T::numbers: return "a sequence of numbers in " + r;
  }
  return "";
}

bool valid(const Field& f, const Entry& e) {
  switch (f.type) {
    case T::number: {
      auto v = safe_input::to_double(e);
      return v && *v >= f.min && *v <= f.max;
    }
    case T::integer: {
      auto v = safe_input::to_int(e);
      return v && static_cast<double>(*v) >= f.min && static_cast<double>(*v) <= f.max;
    }
    case T::text: return e.kind == Kind::scalar && e.text.size() <= 64;
    case T::texts: return e.kind == Kind::sequence;
    case T::numbers: {
      if (e.kind != Kind::sequence) return false;
      for (const auto& item : e.items) {
        Entry x;
        x.text = item;
        auto v = safe_input::to_double(x);
        if (!v || *v < f.min || *v > f.max) return false;
      }
      return true;
    }
  }
  return false;
}

std::string section_of(const std::string& key) {
  const auto dot = key.find('.');
  return dot == std::string::npos ? "" : key.substr(0, dot);
}

// Residuals that exceed a limit are reported as such (not as a bare range).
std::string limit_note(const std::string& key) {
  if (key == "intrinsics.rms_px" || key == "belt_frame.residual_px" || key == "belt.residual_mm" ||
      key == "reject.jitter_ms" || key == "head.residual_px")
    return " (the stated residual limit; recalibrate)";
  return "";
}

class Loader {
 public:
  explicit Loader(fs::path file) : file_(std::move(file)) {}

  static safe_input::Limits limits() {
    safe_input::Limits lim;
    lim.max_file_bytes = kMaxCalibrationFileBytes;
    lim.max_depth = 3;
    return lim;
  }

  CalibrationResult run() { return run(safe_input::parse_file(file_, limits())); }
  CalibrationResult run_text(const std::string& text) {
    return run(safe_input::parse_text(text, limits()));
  }

  CalibrationResult run(const safe_input::ParseResult& parsed) {
    if (auto* e = std::get_if<safe_input::Error>(&parsed))
      return CalibrationError{file_, e->key, e->line, e->expected, e->got};
    const auto& doc = std::get<safe_input::Document>(parsed);
    Calibration c;
    std::vector<std::string> sections;
    for (const Entry& e : doc.entries)
      if (auto err = apply(e, c, sections)) return *err;
    if (auto err = check_required(doc, sections)) return *err;
    if (auto err = fill_per_image(doc, c)) return *err;
    for (const auto& s : sections) {
      if (s == "intrinsics") c.intrinsics.present = true;
      if (s == "belt_frame") c.belt_frame.present = true;
      if (s == "belt") c.belt.present = true;
      if (s == "reject") c.reject.present = true;
      if (s == "head") c.head.present = true;
    }
    if (c.belt_frame.present && c.belt_frame.frame.travel_sign_x == 0)
      return at(doc, "belt_frame.travel_sign_x", "1 or -1", "0");
    return c;
  }

 private:
  std::optional<CalibrationError> apply(const Entry& e, Calibration& c,
                                        std::vector<std::string>& sections) {
    if (e.kind == Kind::mapping && section_of(e.key).empty()) {
      for (const Field& f : fields())
        if (section_of(f.key) == e.key) {
          sections.push_back(e.key);
          return std::nullopt;
        }
    }
    for (const Field& f : fields()) {
      if (e.key != f.key) continue;
      if (!valid(f, e))
        return CalibrationError{file_, e.key, e.line, expectation(f) + limit_note(e.key),
                                safe_input::describe(e)};
      f.set(c, e);
      return std::nullopt;
    }
    return CalibrationError{file_, e.key, e.line,
                            "a key listed in docs/calibration.md", "an unknown key"};
  }

  std::optional<CalibrationError> check_required(const safe_input::Document& doc,
                                                 const std::vector<std::string>& sections) const {
    for (const Field& f : fields()) {
      if (!f.required || doc.find(f.key) != nullptr) continue;
      const std::string s = section_of(f.key);
      const bool in_use = s.empty() || std::find(sections.begin(), sections.end(), s) != sections.end();
      if (in_use) return CalibrationError{file_, f.key, 0, expectation(f) + " (required)", "nothing"};
    }
    return std::nullopt;
  }

  std::optional<CalibrationError> fill_per_image(const safe_input::Document& doc,
                                                 Calibration& c) const {
    const Entry* rms = doc.find("intrinsics.image_rms_px");
    const std::size_t n = c.intrinsics.per_image.size();
    if (rms == nullptr) return n == 0 ? std::nullopt
                                      : std::optional(at(doc, "intrinsics.image_rms_px",
                                                         "one value per image", "none"));
    if (rms->items.size() != n)
      return at(doc, "intrinsics.image_rms_px",
                "one value per entry of intrinsics.images (" + std::to_string(n) + ")",
                std::to_string(rms->items.size()));
    for (std::size_t k = 0; k < n; ++k) {
      Entry x;
      x.text = rms->items[k];
      c.intrinsics.per_image[k].rms_px = *safe_input::to_double(x);
    }
    return std::nullopt;
  }

  CalibrationError at(const safe_input::Document& doc, const std::string& key, std::string expected,
                      std::string got) const {
    const Entry* e = doc.find(key);
    return CalibrationError{file_, key, e ? e->line : 0, std::move(expected), std::move(got)};
  }

  fs::path file_;
};

std::string quoted(const std::string& s) {
  std::string q = "\"";
  for (char ch : s) {
    if (ch == '"' || ch == '\\') q += '\\';
    q += ch;
  }
  return q + "\"";
}

void write_vec(std::ostringstream& o, const char* name, const char* unit, const cv::Vec3d& v) {
  const char* axes[3] = {"x", "y", "z"};
  for (int k = 0; k < 3; ++k) o << "  " << name << axes[k] << unit << ": " << num(v[k]) << "\n";
}

void write_head(std::ostringstream& o, const HeadGeometry& h) {
  o << "head:\n  method: " << quoted(h.method) << "\n  date: " << quoted(h.date) << "\n";
  o << "  fx_px: " << num(h.fx_px) << "\n  fy_px: " << num(h.fy_px) << "\n  cx_px: " << num(h.cx_px)
    << "\n  cy_px: " << num(h.cy_px) << "\n";
  write_vec(o, "pivot_", "_mm", h.base.t_mm);
  write_vec(o, "base_r", "_deg", h.base.rotation_deg);
  write_vec(o, "mount_r", "_deg", h.mount.rotation_deg);
  write_vec(o, "mount_", "_mm", h.mount.t_mm);
  o << "  residual_px: " << num(h.residual_px) << "\n  views: " << h.views << "\n";
}

}  // namespace


CalibrationResult load_calibration(const std::filesystem::path& file) {
  try {
    return Loader(file).run();
  } catch (const std::exception& e) {
    return CalibrationError{file, "", 0, "a loadable calibration file", e.what()};
  }
}

std::string to_yaml(const Calibration& c) {
  std::ostringstream o;
  o << "# cell calibration; see docs/calibration.md. Written by `cell calibrate`.\n";
  o << "schema_version: " << c.schema_version << "\n";
  o << "date: " << quoted(c.date) << "\n";
  if (c.intrinsics.present) {
    const Intrinsics& k = c.intrinsics;
    o << "intrinsics:\n  method: " << quoted(k.method) << "\n  date: " << quoted(k.date) << "\n";
    o << "  image_width: " << k.image_width << "\n  image_height: " << k.image_height << "\n";
    o << "  fx: " << num(k.fx) << "\n  fy: " << num(k.fy) << "\n  cx: " << num(k.cx)
      << "\n  cy: " << num(k.cy) << "\n";
    const char* names[5] = {"k1", "k2", "p1", "p2", "k3"};
    for (int n = 0; n < 5; ++n) o << "  " << names[n] << ": " << num(k.dist[static_cast<std::size_t>(n)]) << "\n";
    o << "  rms_px: " << num(k.rms_px) << "\n";
    o << "  board_cols: " << k.board_cols << "\n  board_rows: " << k.board_rows
      << "\n  square_mm: " << num(k.square_mm) << "\n";
    o << "  images:" << (k.per_image.empty() ? " []" : "") << "\n";
    for (const auto& p : k.per_image) o << "    - " << quoted(p.image) << "\n";
    o << "  image_rms_px:" << (k.per_image.empty() ? " []" : "") << "\n";
    for (const auto& p : k.per_image) o << "    - " << num(p.rms_px) << "\n";
    o << "  refused_images:" << (k.refused_images.empty() ? " []" : "") << "\n";
    for (const auto& r : k.refused_images) o << "    - " << quoted(r) << "\n";
  }
  if (c.belt_frame.present) {
    const auto& b = c.belt_frame;
    o << "belt_frame:\n  method: " << quoted(b.method) << "\n  date: " << quoted(b.date) << "\n";
    o << "  px_per_mm: " << num(b.frame.px_per_mm) << "\n  axis_x_px: " << num(b.frame.axis_x_px)
      << "\n  axis_y_px: " << num(b.frame.axis_y_px) << "\n  travel_sign_x: "
      << b.frame.travel_sign_x << "\n  travel_angle_deg: " << num(b.frame.travel_angle_deg)
      << "\n  residual_px: " << num(b.residual_px) << "\n";
  }
  if (c.belt.present) {
    const auto& b = c.belt;
    o << "belt:\n  method: " << quoted(b.method) << "\n  date: " << quoted(b.date) << "\n";
    o << "  speed_mm_per_s: " << num(b.speed_mm_per_s) << "\n  mm_per_count: " << num(b.mm_per_count)
      << "\n  residual_mm: " << num(b.residual_mm) << "\n  samples: " << b.samples << "\n";
  }
  if (c.reject.present) {
    const auto& r = c.reject;
    o << "reject:\n  method: " << quoted(r.method) << "\n  date: " << quoted(r.date) << "\n";
    o << "  latency_ms: " << num(r.latency_ms) << "\n  jitter_ms: " << num(r.jitter_ms)
      << "\n  arm_x_mm: " << num(r.arm_x_mm) << "\n  fires: " << r.fires << "\n  missed: "
      << r.missed << "\n";
  }
  if (c.head.present) write_head(o, c.head);
  return o.str();
}

std::optional<CalibrationError> validate_calibration(const Calibration& c,
                                                    const std::filesystem::path& file) {
  try {
    auto r = Loader(file).run_text(to_yaml(c));
    if (!r) return r.error();
  } catch (const std::exception& e) {
    return CalibrationError{file, "", 0, "a valid calibration", e.what()};
  }
  return std::nullopt;
}

std::string save_calibration(const std::filesystem::path& file, const Calibration& c) {
  if (auto err = validate_calibration(c, file)) return "not written: " + err->message();
  const std::string text = to_yaml(c);
  const fs::path tmp = file.string() + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return "cannot create " + tmp.string();
  const bool ok = ::write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size()) &&
                  ::fsync(fd) == 0;
  ::close(fd);
  if (!ok) return "cannot write " + tmp.string();
  if (std::rename(tmp.c_str(), file.c_str()) != 0) return "cannot rename onto " + file.string();
  const fs::path dir = file.has_parent_path() ? file.parent_path() : fs::path(".");
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
  return "";
}

std::string utc_now_iso8601() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

}  // namespace calibration
