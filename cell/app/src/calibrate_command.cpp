// `cell calibrate intrinsics|scale|belt|reject`: maintenance's calibration steps. Each step
// computes its part, prints its residuals, and rewrites its section of the calibration file
// (keeping the others); a result above the stated limits is printed and not written.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <charconv>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>

#include "calibration/belt_motion.hpp"
#include "calibration/belt_scale.hpp"
#include "calibration/calibration.hpp"
#include "calibration/intrinsics.hpp"
#include "calibration/pixel_mapper.hpp"
#include "calibration/reject_timing.hpp"
#include "cell/app/commands.hpp"
#include "safe_input/image.hpp"

namespace cell::app {
namespace {

namespace fs = std::filesystem;
using calibration::Calibration;

struct CalibrateOptions {
  std::string file = "calibration.yaml";
  bool fresh = false;
  std::string images, image, frames, timestamps, fires;
  std::string board, part;
  std::string shape = "rect";
  std::string travel = "+x";
  double square_mm = 0.0;
  double interval_ms = 0.0;
  std::optional<double> arm_x_mm, latency_ms, speed_mm_per_s, mm_per_count;
};

[[noreturn]] void fail(const std::string& why) {
  std::cerr << "cell calibrate: " << why << "\n";
  throw CLI::RuntimeError(1);
}

// "9x6" -> (9, 6); "40x25.5" for a part.
std::pair<double, double> parse_pair(const std::string& s, const char* what) {
  const auto x = s.find('x');
  double a = 0, b = 0;
  const char* end = s.data() + s.size();
  if (x == std::string::npos || std::from_chars(s.data(), s.data() + x, a).ptr != s.data() + x ||
      std::from_chars(s.data() + x + 1, end, b).ptr != end || a <= 0 || b <= 0)
    fail(std::string("--") + what + ": expected AxB with positive numbers, got '" + s + "'");
  return {a, b};
}

calibration::BoardSpec board_spec(const CalibrateOptions& o) {
  const auto [c, r] = parse_pair(o.board, "board");
  if (c != static_cast<int>(c) || r != static_cast<int>(r) || c < 3 || r < 3 || c > 50 || r > 50)
    fail("--board: expected COLSxROWS inner corners, each 3..50, got '" + o.board + "'");
  if (!(o.square_mm > 0.0 && o.square_mm <= 1000.0))
    fail("--square: expected the square size in mm, (0, 1000]");
  return {static_cast<int>(c), static_cast<int>(r), o.square_mm};
}

calibration::Travel travel(const std::string& s) {
  if (s == "+x") return calibration::Travel::plus_x;
  if (s == "-x") return calibration::Travel::minus_x;
  if (s == "+y") return calibration::Travel::plus_y;
  if (s == "-y") return calibration::Travel::minus_y;
  fail("--travel: expected +x, -x, +y or -y, got '" + s + "'");
}

Calibration load_existing(const CalibrateOptions& o) {
  std::error_code ec;
  if (o.fresh || !fs::exists(o.file, ec)) return Calibration{};
  auto c = calibration::load_calibration(o.file);
  if (!c) fail(c.error().message() + " (fix it, or start a new file with --new)");
  return c.value();
}

void store(const CalibrateOptions& o, Calibration c) {
  c.date = calibration::utc_now_iso8601();
  const std::string err = calibration::save_calibration(o.file, c);
  if (!err.empty()) fail(err);
  std::cout << "written: " << o.file << "\n";
}

std::vector<fs::path> image_files(const std::string& dir) {
  std::vector<fs::path> files;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    std::string ext = e.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char ch) { return std::tolower(ch); });
    if (ext == ".png" || ext == ".pgm" || ext == ".jpg" || ext == ".jpeg") files.push_back(e.path());
  }
  if (ec) fail("cannot read the folder " + dir + ": " + ec.message());
  std::sort(files.begin(), files.end());
  return files;
}

cv::Mat read_image(const fs::path& f) {
  auto img = safe_input::read_gray_image(f);
  if (!img) fail(f.string() + ": expected " + img.error());
  return img.value();
}

// Lines of comma-separated numbers; an empty field is nullopt. '#' starts a comment.
std::vector<std::vector<std::optional<double>>> read_csv(const std::string& file) {
  std::ifstream in(file);
  if (!in) fail("cannot read " + file);
  std::vector<std::vector<std::optional<double>>> rows;
  std::string line;
  for (int n = 1; std::getline(in, line) && n <= 1000000; ++n) {
    if (const auto h = line.find('#'); h != std::string::npos) line.resize(h);
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::vector<std::optional<double>> row;
    std::size_t start = 0;
    while (true) {
      const auto comma = line.find(',', start);
      std::string field = line.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
      field.erase(0, field.find_first_not_of(" \t\r"));
      field.erase(field.find_last_not_of(" \t\r") + 1);
      double v = 0;
      if (field.empty()) row.emplace_back();
      else if (std::from_chars(field.data(), field.data() + field.size(), v).ptr == field.data() + field.size())
        row.emplace_back(v);
      else
        fail(file + ":" + std::to_string(n) + ": expected a number, got '" + field + "'");
      if (comma == std::string::npos) break;
      start = comma + 1;
    }
    rows.push_back(std::move(row));
  }
  return rows;
}

void run_intrinsics(const CalibrateOptions& o) {
  const auto board = board_spec(o);
  Calibration cal = load_existing(o);
  std::vector<calibration::NamedImage> images;
  for (const auto& f : image_files(o.images)) {
    auto img = safe_input::read_gray_image(f);
    if (img) images.push_back({f.filename().string(), img.value()});
    else std::cout << "unreadable " << f.filename().string() << ": expected " << img.error() << "\n";
  }
  const auto res = calibration::calibrate_intrinsics(images, board);
  for (const auto& p : res.intrinsics.per_image) std::cout << "image " << p.image << "  rms " << p.rms_px << " px\n";
  for (const auto& r : res.intrinsics.refused_images) std::cout << "refused " << r << ": board not found\n";
  if (!res.error.empty()) fail("expected " + res.error);
  const auto& k = res.intrinsics;
  std::cout << "fx " << k.fx << "  fy " << k.fy << "  cx " << k.cx << "  cy " << k.cy << "  k1 "
            << k.dist[0] << "  k2 " << k.dist[1] << "  p1 " << k.dist[2] << "  p2 " << k.dist[3]
            << "\noverall rms " << k.rms_px << " px (limit " << calibration::kMaxReprojectionRmsPx
            << ")\n";
  cal.intrinsics = k;
  cal.intrinsics.date = calibration::utc_now_iso8601();
  store(o, cal);
}

void run_scale(const CalibrateOptions& o) {
  Calibration cal = load_existing(o);
  const cv::Mat img = read_image(o.image);
  calibration::ScaleResult res;
  if (!o.board.empty()) {
    res = calibration::scale_from_chessboard(img, board_spec(o), cal.intrinsics, travel(o.travel));
  } else if (!o.part.empty()) {
    const auto [w, h] = parse_pair(o.part, "part");
    if (o.shape != "rect" && o.shape != "ellipse") fail("--shape: expected rect or ellipse");
    const auto shape = o.shape == "rect" ? calibration::PartShape::rectangle : calibration::PartShape::ellipse;
    res = calibration::scale_from_reference_part(img, w, h, shape, cal.intrinsics, travel(o.travel));
  } else {
    fail("scale: give --board COLSxROWS --square MM, or --part WxH (mm)");
  }
  if (!res.error.empty()) fail(o.image + ": expected " + res.error);
  const auto& f = res.cal.frame;
  std::cout << "px/mm " << f.px_per_mm << "  axis (" << f.axis_x_px << ", " << f.axis_y_px
            << ") px  travel " << o.travel << "  angle " << f.travel_angle_deg << " deg\n"
            << "residual " << res.cal.residual_px << " px = " << res.residual_mm << " mm (limit "
            << calibration::kMaxScaleResidualPx << " px)"
            << (cal.intrinsics.present ? "" : "  [no intrinsics in the file: not undistorted]") << "\n";
  cal.belt_frame = res.cal;
  cal.belt_frame.date = calibration::utc_now_iso8601();
  store(o, cal);
}

void run_belt(const CalibrateOptions& o) {
  Calibration cal = load_existing(o);
  calibration::BeltMotion m;
  if (o.speed_mm_per_s) {
    m.present = true;
    m.method = "entered";
    m.speed_mm_per_s = *o.speed_mm_per_s;
    m.mm_per_count = o.mm_per_count.value_or(0.0);
  } else {
    if (o.frames.empty()) fail("belt: give --frames DIR (with --interval-ms or --timestamps), or --speed-mm-per-s");
    if (!cal.belt_frame.present) fail(o.file + ": expected a belt_frame section; run `cell calibrate scale` first");
    const calibration::PixelMapper mapper(cal);
    const auto files = image_files(o.frames);
    std::vector<std::vector<std::optional<double>>> stamps;
    if (!o.timestamps.empty()) stamps = read_csv(o.timestamps);
    else if (o.interval_ms <= 0.0) fail("belt: give --interval-ms or --timestamps FILE");
    if (!stamps.empty() && stamps.size() != files.size())
      fail(o.timestamps + ": expected one line per frame (" + std::to_string(files.size()) + "), got " +
           std::to_string(stamps.size()));
    std::vector<calibration::TrackSample> samples;
    for (std::size_t i = 0; i < files.size(); ++i) {
      const auto c = calibration::find_part_centroid(read_image(files[i]));
      if (!c) {
        std::cout << "no part in " << files[i].filename().string() << "\n";
        continue;
      }
      calibration::TrackSample s;
      s.t_s = stamps.empty() ? static_cast<double>(i) * o.interval_ms / 1000.0 : stamps[i].at(0).value_or(0.0);
      s.x_mm = mapper.to_belt_mm(*c).x_mm;
      if (!stamps.empty() && stamps[i].size() > 1) s.count = stamps[i][1];
      samples.push_back(s);
    }
    auto res = calibration::fit_belt_motion(samples);
    if (!res.error.empty()) fail("expected " + res.error);
    m = res.motion;
  }
  m.date = calibration::utc_now_iso8601();
  std::cout << "speed " << m.speed_mm_per_s << " mm/s  mm/count " << m.mm_per_count << "  residual "
            << m.residual_mm << " mm over " << m.samples << " frames (limit "
            << calibration::kMaxBeltSpeedResidualMm << " mm)\n";
  cal.belt = m;
  store(o, cal);
}

void run_reject(const CalibrateOptions& o) {
  Calibration cal = load_existing(o);
  calibration::RejectArm a;
  if (o.latency_ms) {
    if (!o.arm_x_mm) fail("reject: an entered --latency-ms needs --arm-x-mm");
    a.present = true;
    a.method = "entered";
    a.latency_ms = *o.latency_ms;
    a.arm_x_mm = *o.arm_x_mm;
  } else {
    if (o.fires.empty()) fail("reject: give --fires CSV (fire_s,confirm_s[,part_x_mm]) or --latency-ms");
    std::vector<calibration::TestFire> fires;
    for (const auto& row : read_csv(o.fires)) {
      if (row.empty() || !row[0]) fail(o.fires + ": expected fire_s on every line");
      fires.push_back({*row[0], row.size() > 1 ? row[1] : std::nullopt, row.size() > 2 ? row[2] : std::nullopt});
    }
    auto res = calibration::fit_reject_arm(fires, o.arm_x_mm);
    if (!res.error.empty()) fail(o.fires + ": expected " + res.error);
    a = res.arm;
  }
  a.date = calibration::utc_now_iso8601();
  std::cout << "latency " << a.latency_ms << " ms  jitter " << a.jitter_ms << " ms (limit "
            << calibration::kMaxRejectJitterMs << ")  arm x " << a.arm_x_mm << " mm  fires " << a.fires
            << "  missed " << a.missed << "\n";
  cal.reject = a;
  store(o, cal);
}

void add_common(CLI::App* sub, CalibrateOptions& o) {
  sub->add_option("--file", o.file, "calibration file to update")->capture_default_str();
  sub->add_flag("--new", o.fresh, "start a new file instead of updating the existing one");
}

}  // namespace

void add_calibrate_command(CLI::App& cli) {
  auto o = std::make_shared<CalibrateOptions>();
  auto* cal = cli.add_subcommand("calibrate", "calibrate the camera, belt frame, belt and reject arm");
  cal->require_subcommand(1);

  auto* intr = cal->add_subcommand("intrinsics", "camera matrix and lens distortion from chessboard images");
  intr->add_option("--images", o->images, "folder of chessboard images (PNG/PGM/JPEG)")->required();
  intr->add_option("--board", o->board, "inner corners, COLSxROWS (e.g. 9x6)")->required();
  intr->add_option("--square", o->square_mm, "square size, mm")->required();
  add_common(intr, *o);
  intr->callback([o] { run_intrinsics(*o); });

  auto* scale = cal->add_subcommand("scale", "px/mm and belt axes from a chessboard on the belt or a reference part");
  scale->add_option("--image", o->image, "image of the board or part on the belt")->required();
  scale->add_option("--board", o->board, "chessboard inner corners, COLSxROWS");
  scale->add_option("--square", o->square_mm, "chessboard square size, mm");
  scale->add_option("--part", o->part, "reference part size WxH, mm");
  scale->add_option("--shape", o->shape, "reference part shape: rect or ellipse")->capture_default_str();
  scale->add_option("--travel", o->travel, "image direction the belt moves: +x -x +y -y")->capture_default_str();
  add_common(scale, *o);
  scale->callback([o] { run_scale(*o); });

  auto* belt = cal->add_subcommand("belt", "belt speed from a part tracked across frames; encoder mm per count");
  belt->add_option("--frames", o->frames, "folder of frames of one part crossing the view, in name order");
  belt->add_option("--interval-ms", o->interval_ms, "time between frames, ms");
  belt->add_option("--timestamps", o->timestamps, "CSV, one line per frame: t_s[,encoder_count]");
  belt->add_option("--speed-mm-per-s", o->speed_mm_per_s, "enter the speed instead of measuring it");
  belt->add_option("--mm-per-count", o->mm_per_count, "with --speed-mm-per-s: the encoder's mm per count");
  add_common(belt, *o);
  belt->callback([o] { run_belt(*o); });

  auto* reject = cal->add_subcommand("reject", "reject arm latency and position from test fires, or entered");
  reject->add_option("--fires", o->fires, "CSV: fire_s,confirm_s[,part_x_mm]; empty confirm_s = missed");
  reject->add_option("--latency-ms", o->latency_ms, "enter the latency instead of measuring it");
  reject->add_option("--arm-x-mm", o->arm_x_mm, "arm position on the belt from the optical axis, mm");
  add_common(reject, *o);
  reject->callback([o] { run_reject(*o); });
}

}  // namespace cell::app
