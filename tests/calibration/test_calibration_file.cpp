#include <doctest/doctest.h>

#include <unistd.h>

#include <fstream>
#include <sstream>

#include "calibration/calibration.hpp"

namespace fs = std::filesystem;

namespace {

struct TempFile {
  fs::path path = fs::temp_directory_path() / ("cell-calib-test-" + std::to_string(getpid()) + ".yaml");
  ~TempFile() {
    std::error_code ec;
    fs::remove(path, ec);
  }
};

calibration::Calibration sample() {
  calibration::Calibration c;
  c.date = "2026-12-13T06:00:00Z";
  auto& k = c.intrinsics;
  k.present = true;
  k.date = c.date;
  k.image_width = 640, k.image_height = 480;
  k.fx = 801.25, k.fy = 800.5, k.cx = 323.1, k.cy = 236.4;
  k.dist = {-0.22, 0.09, 0.0008, -0.0005, 0.001};
  k.rms_px = 0.07;
  k.per_image = {{"a.png", 0.06}, {"b, c.png", 0.08}};
  k.refused_images = {"blank.png"};
  k.board_cols = 9, k.board_rows = 6, k.square_mm = 15;
  c.belt_frame.present = true;
  c.belt_frame.frame.px_per_mm = 2.0031;
  c.belt_frame.frame.travel_sign_x = -1;
  c.belt_frame.frame.travel_angle_deg = 1.5;
  c.belt_frame.residual_px = 0.04;
  c.belt.present = true;
  c.belt.speed_mm_per_s = 250.0;
  c.belt.mm_per_count = 0.05;
  c.belt.residual_mm = 0.02;
  c.reject.present = true;
  c.reject.latency_ms = 12.0;
  c.reject.jitter_ms = 0.8;
  c.reject.arm_x_mm = 412.0;
  return c;
}

std::string read(const fs::path& p) {
  std::ifstream in(p);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}
void write(const fs::path& p, const std::string& t) { std::ofstream(p) << t; }
void replace(const fs::path& p, const std::string& from, const std::string& to) {
  std::string t = read(p);
  const auto pos = t.find(from);
  REQUIRE(pos != std::string::npos);
  write(p, t.replace(pos, from.size(), to));
}

}  // namespace

TEST_CASE("calibration_file_round_trips_through_save_and_load") {
  TempFile f;
  REQUIRE(calibration::save_calibration(f.path, sample()).empty());
  const auto c = calibration::load_calibration(f.path);
  REQUIRE_MESSAGE(c.has_value(), c.error().message());
  CHECK(calibration::to_yaml(c.value()) == calibration::to_yaml(sample()));
  CHECK(c->intrinsics.per_image[1].image == "b, c.png");
  CHECK(c->belt_frame.frame.travel_sign_x == -1);
  CHECK(c->reject.arm_x_mm == 412.0);
}

TEST_CASE("calibration_with_residuals_above_the_stated_limit_is_refused") {
  TempFile f;
  REQUIRE(calibration::save_calibration(f.path, sample()).empty());
  replace(f.path, "rms_px: 0.07", "rms_px: 0.9");
  const auto c = calibration::load_calibration(f.path);
  REQUIRE_FALSE(c.has_value());
  const std::string m = c.error().message();
  CAPTURE(m);
  CHECK(c.error().key == "intrinsics.rms_px");
  CHECK(c.error().line > 0);
  CHECK(m.find("stated residual limit") != std::string::npos);
  CHECK(m.find(f.path.string()) == 0);

  REQUIRE(calibration::save_calibration(f.path, sample()).empty());
  replace(f.path, "jitter_ms: 0.8", "jitter_ms: 9");
  CHECK(calibration::load_calibration(f.path).error().key == "reject.jitter_ms");
}

TEST_CASE("malformed_calibration_files_name_the_key") {
  TempFile f;
  struct Case {
    const char* from;
    const char* to;
    const char* key;
  };
  const Case cases[] = {
      {"fx: 801.25", "fx: -3", "intrinsics.fx"},
      {"fx: 801.25", "fx: .nan", "intrinsics.fx"},
      {"  px_per_mm: 2.0031\n", "", "belt_frame.px_per_mm"},
      {"travel_sign_x: -1", "travel_sign_x: 0", "belt_frame.travel_sign_x"},
      {"mm_per_count: 0.05", "mm_per_cont: 0.05", "belt.mm_per_cont"},
      {"    - 0.08\n", "", "intrinsics.image_rms_px"},
      {"schema_version: 1", "schema_version: 3", "schema_version"},
  };
  for (const Case& c : cases) {
    CAPTURE(c.to);
    REQUIRE(calibration::save_calibration(f.path, sample()).empty());
    replace(f.path, c.from, c.to);
    const auto r = calibration::load_calibration(f.path);
    REQUIRE_FALSE(r.has_value());
    CHECK(r.error().key == c.key);
  }
  write(f.path, "a: &x 1\nb: *x\n");
  CHECK(calibration::load_calibration(f.path).error().expected.find("no anchors") != std::string::npos);
}
