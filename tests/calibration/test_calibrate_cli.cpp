// The `cell calibrate` subcommands run as a maintenance technician would run them, on rendered
// images written to disk, building one calibration file step by step.
#include <doctest/doctest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <fstream>

#include <opencv2/imgcodecs.hpp>

#include "board_renderer.hpp"
#include "calibration/calibration.hpp"
#include "support/command.hpp"

using cell_tests::CommandRun;
using cell_tests::run_cell;

namespace fs = std::filesystem;
using namespace calib_test;

namespace {

}  // namespace

TEST_CASE("calibrate_subcommands_build_one_calibration_file") {
  const fs::path dir = fs::temp_directory_path() / ("cell-calib-cli-" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "boards");
  const TrueCamera truth;
  const RayMap rays(truth, 2);
  const calibration::BoardSpec board{9, 6, 15.0};
  const double poses[][6] = {{20, 0, 5, 0, 0, 420},   {-20, 0, -5, 10, 0, 420}, {0, 25, 3, 0, 10, 430},
                             {0, -25, -3, -10, 0, 430}, {15, 15, 10, 40, 30, 450}, {-15, -15, 5, -40, -30, 450},
                             {30, 0, 0, 0, 0, 480},   {0, 30, 0, 0, 0, 480}};
  int n = 0;
  for (const auto& p : poses) {
    cv::Vec3d r, t;
    board_pose(board, p[0], p[1], p[2], p[3], p[4], p[5], r, t);
    ++n;
    REQUIRE(cv::imwrite((dir / "boards" / ("b" + std::to_string(n) + ".png")).string(),
                        render_board(rays, board, r, t, 1.5, static_cast<std::uint64_t>(n))));
  }
  REQUIRE(cv::imwrite((dir / "boards" / "empty.png").string(), cv::Mat(480, 640, CV_8UC1, cv::Scalar(100))));
  const std::string file = (dir / "calibration.yaml").string();

  const CommandRun intr = run_cell("calibrate intrinsics --images " + (dir / "boards").string() +
                       " --board 9x6 --square 15 --file " + file);
  CAPTURE(intr.out);
  REQUIRE(intr.status == 0);
  CHECK(intr.out.find("refused empty.png: board not found") != std::string::npos);
  CHECK(intr.out.find("overall rms") != std::string::npos);

  cv::Vec3d r, t;
  board_pose(board, 0, 0, 2.0, 0, 0, 400, r, t);
  REQUIRE(cv::imwrite((dir / "belt.png").string(), render_board(rays, board, r, t, 1.5, 77)));
  const CommandRun scale = run_cell("calibrate scale --image " + (dir / "belt.png").string() +
                        " --board 9x6 --square 15 --file " + file);
  CAPTURE(scale.out);
  REQUIRE(scale.status == 0);

  std::ofstream(dir / "fires.csv") << "# fire_s,confirm_s,part_x_mm\n0.0,0.012,400.1\n1.0,1.0115,399.8\n"
                                      "2.0,,\n3.0,3.0125,400.3\n";
  const CommandRun rej = run_cell("calibrate reject --fires " + (dir / "fires.csv").string() + " --file " + file);
  CAPTURE(rej.out);
  REQUIRE(rej.status == 0);
  CHECK(rej.out.find("missed 1") != std::string::npos);

  const CommandRun belt = run_cell("calibrate belt --speed-mm-per-s 250 --mm-per-count 0.05 --file " + file);
  REQUIRE(belt.status == 0);

  const auto cal = calibration::load_calibration(file);
  REQUIRE_MESSAGE(cal.has_value(), cal.error().message());
  CHECK(cal->intrinsics.present);
  CHECK(cal->intrinsics.fx == doctest::Approx(truth.fx).epsilon(0.005));
  CHECK(cal->intrinsics.refused_images == std::vector<std::string>{"empty.png"});
  CHECK(cal->belt_frame.frame.px_per_mm == doctest::Approx(truth.fx / 400.0).epsilon(0.005));
  CHECK(cal->reject.latency_ms == doctest::Approx(12.0).epsilon(0.01));
  CHECK(cal->reject.missed == 1);
  CHECK(cal->belt.speed_mm_per_s == 250.0);
  CHECK(cal->belt.method == "entered");

  // A bad input is refused with its reason and leaves the file as it was.
  const std::string before = calibration::to_yaml(cal.value());
  const CommandRun bad = run_cell("calibrate scale --image " + (dir / "boards" / "empty.png").string() +
                      " --board 9x6 --square 15 --file " + file);
  CHECK(bad.status == 1);
  CHECK(bad.out.find("found none") != std::string::npos);
  CHECK(calibration::to_yaml(calibration::load_calibration(file).value()) == before);
  fs::remove_all(dir);
}

// The whole maintenance chain on the simulated line: a chessboard lying on the belt, seen by the
// simulated camera's geometry (3 px/mm, optical axis at the image centre, no distortion), gives the
// belt frame; the arm is entered; `cell run --calibration` then works in that frame and aims by it.
TEST_CASE("cell_run_works_in_the_calibrated_belt_frame_and_refuses_a_calibration_over_its_limits") {
  const fs::path dir = fs::temp_directory_path() / ("cell-calib-run-" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  TrueCamera sim_camera;
  sim_camera.fx = sim_camera.fy = 3.0 * 400.0;  // 3 px/mm at 400 mm
  sim_camera.cx = 319.5;                         // the image centre, in pixel-centre coordinates
  sim_camera.cy = 239.5;
  sim_camera.dist = {};
  const RayMap rays(sim_camera, 2);
  const calibration::BoardSpec board{9, 6, 10.0};
  cv::Vec3d r, t;
  board_pose(board, 0, 0, 0, 0, 0, 400, r, t);
  REQUIRE(cv::imwrite((dir / "belt.png").string(), render_board(rays, board, r, t, 1.0, 5)));

  auto calibrate = [&](const std::string& file, double arm_x_mm) {
    const CommandRun scale = run_cell("calibrate scale --new --image " + (dir / "belt.png").string() +
                          " --board 9x6 --square 10 --file " + file);
    CAPTURE(scale.out);
    REQUIRE(scale.status == 0);
    const CommandRun rej = run_cell("calibrate reject --latency-ms 15 --arm-x-mm " + std::to_string(arm_x_mm) + " --file " + file);
    CAPTURE(rej.out);
    REQUIRE(rej.status == 0);
  };
  const std::string good = (dir / "good.yaml").string();
  const std::string arm_off = (dir / "arm-off.yaml").string();
  calibrate(good, 300.0);    // where the simulated arm is (cell run's default --arm-x)
  calibrate(arm_off, 304.0); // an arm measured 4 mm wrong
  const auto cal = calibration::load_calibration(good);
  REQUIRE_MESSAGE(cal.has_value(), cal.error().message());
  CHECK(cal->belt_frame.frame.px_per_mm == doctest::Approx(3.0).epsilon(0.002));

  const std::string short_run = std::string("run --product gear --parts 12 --speed 400 --defect-rate 0.5 --seed 5 --json --recipes ") +
                                CELL_SOURCE_DIR "/recipes/products --calibration ";
  const CommandRun ok = run_cell(short_run + good);
  CAPTURE(ok.out);
  REQUIRE(ok.status == 0);
  const auto max_error = [](const std::string& out) {
    const auto at = out.find("\"reject_error_max_mm\"", out.find("\"total\""));
    REQUIRE(at != std::string::npos);
    return std::stod(out.substr(out.find(':', at) + 1));
  };
  CHECK(max_error(ok.out) < 1.0);
  // The cell believes the calibration: an arm calibrated 4 mm downstream of where it is fires late
  // by those 4 mm.
  const CommandRun off = run_cell(short_run + arm_off);
  CHECK(max_error(off.out) > 3.0);

  // A belt frame fitted worse than the stated limit is refused at start, naming file and key.
  std::string text = calibration::to_yaml(cal.value());
  const auto key = text.find("residual_px:", text.find("belt_frame:"));
  REQUIRE(key != std::string::npos);
  text.replace(key, text.find('\n', key) - key, "residual_px: 0.9");
  std::ofstream(dir / "over.yaml") << text;
  const CommandRun over = run_cell(short_run + (dir / "over.yaml").string());
  CAPTURE(over.out);
  CHECK(over.status == 2);
  CHECK(over.out.find("over.yaml") != std::string::npos);
  CHECK(over.out.find("residual_px") != std::string::npos);
  fs::remove_all(dir);
}
