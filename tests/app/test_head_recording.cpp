// `cell run --record DIR` with the simulated pan/tilt head: the follow's per-frame trace adds up to
// the run's own head table, the head camera's view is recorded frame for frame beside it (the
// followed gear where the trace says it is), and head_error.png draws the error over time.
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "cell/app/head_recording.hpp"
#include "cell/app/sim_run.hpp"
#include "cell/camera/file_camera.hpp"
#include "cell/vision/detector.hpp"
#include "short_run.hpp"

namespace fs = std::filesystem;
using cell::app::HeadTraceRow;

namespace {

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("cell-head-recording-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(d);
  return d;
}

cell::app::LineConfig followed_line(double speed_mm_s, cell::tracking::AimLaw law) {
  cell::app::SimRunOptions o = short_run("gear", 10, 31, 0.3);
  o.speed_mm_s = speed_mm_s;
  cell::app::LineConfig c = cell::app::to_line_config(o);
  c.head.kind = cell::app::HeadKind::sim;
  c.head.aim.law = law;
  return c;
}

}  // namespace

TEST_CASE("the recorded trace of a follow adds up to the run's head table, for both laws") {
  for (const auto law : {cell::tracking::AimLaw::predictive, cell::tracking::AimLaw::region_division}) {
    INFO(cell::tracking::to_string(law));
    const fs::path dir = fresh_dir(cell::tracking::to_string(law));
    cell::app::RunHooks hooks;
    hooks.record_dir = dir;
    hooks.record_format = cell::camera::RecordingFormat::png;
    const cell::app::LineConfig c = followed_line(400.0, law);
    const auto run = cell::app::run_line(c, hooks);
    REQUIRE(run.tables.size() == 1);
    REQUIRE(run.tables[0].head.has_value());
    const cell::tracking::AimStats& table = run.tables[0].head->aim;
    REQUIRE(table.follows >= 1);

    const std::vector<HeadTraceRow> rows = cell::app::read_head_trace(dir / cell::app::kHeadTraceFile);
    // One row per frame the loop placed, in order.
    CHECK(rows.size() == run.tables[0].counters.frames);
    for (std::size_t i = 1; i < rows.size(); ++i) CHECK(rows[i].frame > rows[i - 1].frame);
    const double tol_x = c.head.aim.tolerance_fraction * c.head.aim.image_width_px / 2.0;
    const double tol_y = c.head.aim.tolerance_fraction * c.head.aim.image_height_px / 2.0;
    std::uint64_t followed_rows = 0;
    for (const HeadTraceRow& r : rows) {
      CHECK(r.tolerance_x_px == doctest::Approx(tol_x));
      CHECK(r.tolerance_y_px == doctest::Approx(tol_y));
      if (!r.error_x_px) continue;
      ++followed_rows;
      CHECK(r.seq.has_value());
      // Inside the tolerance area exactly when the error is within its bounds (to the CSV's 0.001 px).
      const bool inside = std::abs(*r.error_x_px) <= tol_x + 1e-3 && std::abs(*r.error_y_px) <= tol_y + 1e-3;
      const bool clearly = std::abs(std::abs(*r.error_x_px) - tol_x) > 1e-3 && std::abs(std::abs(*r.error_y_px) - tol_y) > 1e-3;
      if (clearly) CHECK(r.inside == inside);
    }
    CHECK(followed_rows == table.error_frames);
    const cell::app::HeadTraceFigures f = cell::app::figures_of(rows);
    CHECK(f.error_rms_px == doctest::Approx(table.error_rms_px()).epsilon(1e-4));
    CHECK(f.error_max_px == doctest::Approx(table.error_max_px).epsilon(1e-4));
    CHECK(f.follow_s == doctest::Approx(table.follow_s).epsilon(1e-4));
    CHECK(f.inside_share() == doctest::Approx(table.inside_share()).epsilon(1e-4));

    // The picture: drawn, with the tolerance area's band (green) and the error's points.
    const cv::Mat png = cv::imread((dir / cell::app::kHeadErrorPicture).string(), cv::IMREAD_COLOR);
    REQUIRE_FALSE(png.empty());
    CHECK(png.cols == 1000);
    int band = 0, error = 0;
    for (int y = 0; y < png.rows; ++y)
      for (int x = 0; x < png.cols; ++x) {
        const cv::Vec3b p = png.at<cv::Vec3b>(y, x);
        band += p == cv::Vec3b(205, 240, 205);
        error += p == cv::Vec3b(200, 60, 20) || p == cv::Vec3b(20, 20, 220);
      }
    CHECK(band > 10000);
    CHECK(error > 100);

    // The head camera's view, one recorded frame per row, the same sequence numbers.
    plc_io::VirtualClock clock;
    cell::camera::FileCamera head_view({(dir / cell::app::kHeadFramesFolder).string(), "", 0, 0, 0}, clock);
    REQUIRE(head_view.open().ok());
    cell::vision::Detector detector;
    std::size_t i = 0, near_checked = 0, near_found = 0;
    cell::camera::Frame frame;
    while (head_view.grab(frame, plc_io::ns_from_s(1.0)).ok()) {
      REQUIRE(i < rows.size());
      CHECK(frame.sequence == rows[i].frame);
      const auto blobs = detector.detect(frame.image);
      // Held still on the part (a small error, the head not swinging): the detector's box is on it.
      const HeadTraceRow& r = rows[i];
      if (r.error_x_px && i > 0 && rows[i - 1].error_x_px && std::hypot(*r.error_x_px, *r.error_y_px) < 15.0) {
        ++near_checked;
        const double ex = 320.0 + *r.error_x_px, ey = 240.0 + *r.error_y_px;
        for (const auto& b : blobs) {
          const double d = std::hypot(b.box_px.x + b.box_px.width / 2.0 - ex, b.box_px.y + b.box_px.height / 2.0 - ey);
          if (d < 6.0) {
            ++near_found;
            break;
          }
        }
      }
      ++i;
    }
    CHECK(i == rows.size());
    MESSAGE("head frames with a small error: " << near_checked << ", the detector's box on the part in " << near_found);
    // The predictive law holds the part near the centre for whole follows (region division's
    // discrete moves rarely do at 400 mm/s); wherever it is held, the view shows it there.
    if (law == cell::tracking::AimLaw::predictive) CHECK(near_checked >= 5);
    CHECK(10 * near_found >= 9 * near_checked);
    fs::remove_all(dir);
  }
}

TEST_CASE("a malformed head trace is refused naming the file and the line") {
  const fs::path dir = fresh_dir("bad");
  fs::create_directories(dir);
  const fs::path csv = dir / cell::app::kHeadTraceFile;
  {
    std::ofstream out(csv);
    out << "time_s,frame,travel_mm,pan_deg,tilt_deg,state,seq,error_x_px,error_y_px,inside,follow_dt_s,tolerance_x_px,"
           "tolerance_y_px\n";
    out << "0.1,1,4.0,0,0,idle,,,,0,0,80,60\n";
    out << "0.2,2,8.0,0,0,following,3,12.5,,1,0.1,80,60\n";
  }
  try {
    (void)cell::app::read_head_trace(csv);
    FAIL("a row with error_x_px but no error_y_px was read");
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    CHECK(what.find(csv.string() + ":3") != std::string::npos);
    CHECK(what.find("error_y_px") != std::string::npos);
  }
  fs::remove_all(dir);
}
