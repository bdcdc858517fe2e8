// Footage as a camera, end to end through `cell`:
// - a simulated run recorded with --record, replayed through camera kind file (its own clock and
//   belt) and scored with the truth the simulator wrote, gives the same verdicts, positions and
//   aims as the live run;
// - footage drawn here (hex nuts and washers on a woven belt: not the simulator's renderer), with
//   a truth file written here, taught with `cell teach` and replayed by `cell run --line`: every part
//   judged as its truth says.
#include <doctest/doctest.h>

#include <sys/wait.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cell/camera/frame_recorder.hpp"
#include "cell/line/truth.hpp"
#include "support/command.hpp"

using cell_tests::CommandRun;
using cell_tests::run_cell;

namespace fs = std::filesystem;

namespace {

class TempDir {
 public:
  TempDir() {
    std::string t = (fs::temp_directory_path() / "cell-footage-XXXXXX").string();
    REQUIRE(mkdtemp(t.data()) != nullptr);
    path_ = t;
  }
  ~TempDir() {
    if (std::getenv("CELL_KEEP_TMP") == nullptr) fs::remove_all(path_);
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

std::vector<nlohmann::json> json_lines(const fs::path& file) {
  std::ifstream in(file);
  std::vector<nlohmann::json> v;
  for (std::string line; std::getline(in, line);) v.push_back(nlohmann::json::parse(line));
  return v;
}

nlohmann::json json_of(const std::string& out) {
  const auto start = out.find("{\n");
  REQUIRE(start != std::string::npos);
  return nlohmann::json::parse(out.substr(start));
}

// ---- footage drawn here -------------------------------------------------------------------------

constexpr double kPxPerMm = 2.0;
constexpr int kW = 640, kH = 480, kSuper = 4;

// A light woven belt, fixed to the belt: its pattern at belt coordinate (x_mm - travel) moves with it.
double belt_gray(double belt_x_px, double y_px) {
  return 165 + 10 * std::sin((belt_x_px + y_px) * 0.05 / 1.0) * std::sin((belt_x_px - y_px) * 0.05);
}

struct DrawnPart {
  double u_mm = 0, y_mm = 0, angle_deg = 0;
  bool nut = true;
  int defect = 0;  // 0 good; 1 chipped rim; 2 radial crack; 3 bright scratch (each plain enough to be
                   // caught under teach's light range: gain 0.85..1.15, offset +-8)
};

// The part drawn at kSuper x resolution around its centre: gray and coverage, to be blended.
void draw_part(const DrawnPart& p, double cx_px, double cy_px, cv::Mat& frame) {
  const int half = 40;  // px at 1x: the part fits in 80x80
  const int x0 = static_cast<int>(std::floor(cx_px)) - half, y0 = static_cast<int>(std::floor(cy_px)) - half;
  const cv::Size big(2 * half * kSuper, 2 * half * kSuper);
  cv::Mat gray(big, CV_8UC1, cv::Scalar(0)), cover(big, CV_8UC1, cv::Scalar(0));
  const cv::Point2d c((cx_px - x0) * kSuper, (cy_px - y0) * kSuper);
  const double r_out = 17 * kPxPerMm * kSuper, r_in = 7 * kPxPerMm * kSuper;
  auto pt = [&](double a, double r) { return cv::Point(static_cast<int>(c.x + r * std::cos(a)), static_cast<int>(c.y + r * std::sin(a))); };
  const double a0 = p.angle_deg * std::numbers::pi / 180.0;
  std::vector<cv::Point> outline;
  if (p.nut) {
    for (int i = 0; i < 6; ++i) outline.push_back(pt(a0 + i * std::numbers::pi / 3.0, r_out));
  } else {
    for (int i = 0; i < 180; ++i) outline.push_back(pt(i * 2.0 * std::numbers::pi / 180.0, r_out));
  }
  cv::fillConvexPoly(gray, outline, cv::Scalar(85), cv::LINE_AA);
  cv::fillConvexPoly(cover, outline, cv::Scalar(255), cv::LINE_AA);
  cv::circle(gray, c, static_cast<int>(r_out * 0.75), cv::Scalar(110), 3 * kSuper, cv::LINE_AA);  // a chamfer ring
  cv::circle(cover, c, static_cast<int>(r_in), cv::Scalar(0), cv::FILLED, cv::LINE_AA);          // the bore
  // A chip bitten out of the rim, in the middle of a flat (a corner is the least stable place to look).
  if (p.defect == 1)
    cv::circle(cover, pt(a0 + std::numbers::pi / 6.0, r_out * 0.87), 8 * kSuper, cv::Scalar(0), cv::FILLED, cv::LINE_AA);
  if (p.defect == 2) cv::line(gray, pt(a0, r_in + 3 * kSuper), pt(a0, r_out - 4 * kSuper), cv::Scalar(0), 3 * kSuper, cv::LINE_AA);
  if (p.defect == 3)
    cv::line(gray, pt(a0 + 2.2, r_out * 0.55), pt(a0 + 2.9, r_out * 0.6), cv::Scalar(200), 2 * kSuper, cv::LINE_AA);
  // Premultiplied by coverage and area-averaged down, then blended over the belt.
  cv::Mat g32, c32, pm, pm_small, a_small;
  gray.convertTo(g32, CV_32F);
  cover.convertTo(c32, CV_32F, 1.0 / 255.0);
  pm = g32.mul(c32);
  cv::resize(pm, pm_small, cv::Size(2 * half, 2 * half), 0, 0, cv::INTER_AREA);
  cv::resize(c32, a_small, cv::Size(2 * half, 2 * half), 0, 0, cv::INTER_AREA);
  for (int y = 0; y < a_small.rows; ++y)
    for (int x = 0; x < a_small.cols; ++x) {
      const int fx = x0 + x, fy = y0 + y;
      if (fx < 0 || fy < 0 || fx >= frame.cols || fy >= frame.rows) continue;
      const double alpha = a_small.at<float>(y, x);
      double& dst = frame.at<double>(fy, fx);
      dst = (1 - alpha) * dst + pm_small.at<float>(y, x);
    }
}

// One frame of the belt at `travel_mm` with the parts on it, then light and noise.
cv::Mat draw_frame(const std::vector<DrawnPart>& parts, double travel_mm) {
  cv::Mat f(kH, kW, CV_64F);
  const double shift_px = travel_mm * kPxPerMm;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) f.at<double>(y, x) = belt_gray(x - shift_px, y);
  for (const DrawnPart& p : parts) {
    const double cx = kW / 2.0 + (p.u_mm + travel_mm) * kPxPerMm, cy = kH / 2.0 + p.y_mm * kPxPerMm;
    if (cx < -60 || cx > kW + 60) continue;
    draw_part(p, cx, cy, f);
  }
  cv::Mat noise(f.size(), CV_64F);
  cv::randn(noise, 0, 2.0);
  f += noise;
  cv::Mat out;
  f.convertTo(out, CV_8U);
  return out;
}

// A still with one part near the middle, for teach (its own image, as `cell teach` takes them).
cv::Mat draw_still(DrawnPart p, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  p.u_mm = u(rng) * 20;
  p.y_mm = u(rng) * 15;
  return draw_frame({p}, 0.0);
}

}  // namespace

TEST_CASE("a recorded simulated run replays through the file camera with the same verdicts, positions and aims") {
  TempDir tmp;
  const fs::path rec = tmp.path() / "rec", truth = tmp.path() / "truth.json";
  const CommandRun live = run_cell("run --product can --parts 12 --speed 400 --seed 3 --record " + rec.string() +
                            " --write-truth " + truth.string() + " --events " + (tmp.path() / "live.jsonl").string() +
                            " --json");
  CAPTURE(live.out);
  REQUIRE(live.status == 0);
  REQUIRE(fs::exists(rec / "frames.jsonl"));
  const CommandRun replay = run_cell("run --camera file:" + rec.string() + " --recipe can330 --truth " + truth.string() +
                              " --events " + (tmp.path() / "replay.jsonl").string() + " --json");
  CAPTURE(replay.out);
  REQUIRE(replay.status == 0);
  const auto a = json_lines(tmp.path() / "live.jsonl"), b = json_lines(tmp.path() / "replay.jsonl");
  REQUIRE(a.size() == 12);
  REQUIRE(b.size() == a.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    CAPTURE(i);
    for (const char* k : {"verdict", "reason", "score", "angle_deg", "belt_u_mm", "lead_u_mm", "x_mm", "y_mm",
                          "capture_time_s", "belt_travel_mm", "reject_scheduled"})
      CHECK(a[i][k] == b[i][k]);
    CHECK(a[i]["truth"]["index"] == b[i]["truth"]["index"]);
  }
  // The same truth rows, scored from the file the simulator wrote.
  const auto jl = json_of(live.out)["total"], jr = json_of(replay.out)["total"];
  for (const char* k : {"frames", "parts_on_belt", "correct_accepts", "correct_rejects", "escapes", "false_rejects",
                        "never_judged", "duplicate_verdicts", "rejects_fired"})
    CHECK(jl[k] == jr[k]);
  CHECK(jr["camera_faults"] == 0);
}

TEST_CASE("footage drawn by the test, taught with cell teach and replayed, is judged as its truth says") {
  for (const bool nut : {true, false}) {
    CAPTURE(nut);
    TempDir tmp;
    std::mt19937 rng(nut ? 11 : 12);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const std::string name = nut ? "drawn-nut" : "drawn-washer";
    // Teach from 12 good and 6 bad stills.
    for (const char* d : {"good", "bad"}) fs::create_directories(tmp.path() / "teach" / d);
    for (int i = 0; i < 18; ++i) {
      DrawnPart p;
      p.nut = nut;
      p.angle_deg = u(rng) * 360.0;
      p.defect = i < 12 ? 0 : 1 + i % 3;
      const fs::path f = tmp.path() / "teach" / (i < 12 ? "good" : "bad") / ("s" + std::to_string(i) + ".png");
      REQUIRE(cv::imwrite(f.string(), draw_still(p, rng)));
    }
    const CommandRun t = run_cell("teach --good " + (tmp.path() / "teach" / "good").string() + " --bad " +
                           (tmp.path() / "teach" / "bad").string() + " --name " + name + " --number 9 --library " +
                           (tmp.path() / "lib").string() + " --px-per-mm 2");
    CAPTURE(t.out);
    REQUIRE(t.status == 0);

    // 12 parts on a belt at 200 mm/s seen at 20 Hz, a third defective; the truth in the cell's frame.
    std::vector<DrawnPart> parts;
    cell::line::Truth truth;
    double u_mm = -kW / kPxPerMm / 2.0 - 30.0;
    for (int i = 0; i < 12; ++i) {
      DrawnPart p;
      p.nut = nut;
      p.u_mm = u_mm;
      p.y_mm = (u(rng) * 2 - 1) * 15.0;  // across the belt as the teach stills lie
      p.angle_deg = u(rng) * 360.0;
      p.defect = i % 3 == 1 ? 1 + (i / 3) % 3 : 0;
      parts.push_back(p);
      truth.parts.push_back({static_cast<std::uint64_t>(i), p.u_mm, p.y_mm, 34.0, p.defect == 0,
                             std::string(nut ? "nut " : "washer ") + std::to_string(i)});
      u_mm -= 70.0 + u(rng) * 40.0;
    }
    cell::line::save_truth(truth, tmp.path() / "truth.json");
    const double speed_mm_s = 200.0, fps = 20.0;
    const double end_travel = -u_mm + kW / kPxPerMm;
    {
      cell::camera::FrameRecorderConfig rc;
      rc.folder = (tmp.path() / "footage").string();
      rc.format = cell::camera::RecordingFormat::png;
      rc.wait_when_full = true;
      cell::camera::FrameRecorder recorder(rc);
      for (std::uint64_t k = 0;; ++k) {
        const double t_s = static_cast<double>(k) / fps, travel = speed_mm_s * t_s;
        if (travel > end_travel) break;
        cell::camera::Frame f;
        f.image = draw_frame(parts, travel);
        f.exposure = static_cast<plc_io::TimeNs>(std::llround(t_s * 1e9));
        f.sequence = k;
        REQUIRE(recorder.submit(f, travel));
      }
      recorder.close();
      REQUIRE(recorder.counts().frames_dropped == 0);
    }
    std::ofstream(tmp.path() / "line.yaml") << "line:\n  name: drawn\n"
                                               "camera:\n  kind: file\n  path: footage\n"
                                               "calibration:\n  px_per_mm: 2\n"
                                               "recipes:\n  library: lib\n  active: " << name << "\n"
                                               "reject:\n  arm_x_mm: 400\n"
                                               "reject_output:\n  kind: none\n"
                                               "confirm_input:\n  kind: none\n"
                                               "encoder:\n  kind: recorded\n";
    const CommandRun check = run_cell("line check " + (tmp.path() / "line.yaml").string());
    CAPTURE(check.out);
    REQUIRE(check.status == 0);
    const CommandRun r = run_cell("run --line " + (tmp.path() / "line.yaml").string() + " --truth " +
                           (tmp.path() / "truth.json").string() + " --json");
    CAPTURE(r.out);
    CHECK(r.status == 0);
    const auto total = json_of(r.out)["total"];
    CHECK(total["parts_on_belt"] == 12);
    CHECK(total["correct_accepts"] == 8);
    CHECK(total["correct_rejects"] == 4);
    CHECK(total["escapes"] == 0);
    CHECK(total["false_rejects"] == 0);
    CHECK(total["never_judged"] == 0);
    CHECK(total["duplicate_verdicts"] == 0);
    CHECK(total["rejects_fired"] == 4);
  }
}
