// Aim controller benchmark (single thread): the cost of one update() per frame for each law while
// following a part with a sighting in every frame, and of one aim (Newton solve) alone. Prints one
// JSON object. Baseline in the same run: cv::Rodrigues of one rotation vector (a unit of small
// OpenCV work, to judge how loaded the machine was).
#include <algorithm>
#include <chrono>
#include <iostream>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>

#include "calibration/head_geometry.hpp"
#include "cell/tracking/aim_controller.hpp"

using namespace cell::tracking;
using Clock = std::chrono::steady_clock;

namespace {

constexpr int kRounds = 15;     // medians over rounds
constexpr int kPerRound = 2000;  // calls per round

template <class F>
nlohmann::json time_us(F&& f) {
  std::vector<double> per_call;
  for (int r = 0; r < kRounds; ++r) {
    const auto t0 = Clock::now();
    for (int i = 0; i < kPerRound; ++i) f(i);
    per_call.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count() / kPerRound);
  }
  std::sort(per_call.begin(), per_call.end());
  return {{"median_us", per_call[kRounds / 2]}, {"min_us", per_call.front()}, {"max_us", per_call.back()}};
}

// A follow at 400 mm/s, 12 frames/s: the part (seen at its true pixel) and the head at the pose it
// was sent to. The controller restarts every 10 frames so it is always mid-follow, never idle.
nlohmann::json bench_law(AimLaw law) {
  const auto geometry = calibration::down_looking_head(1200, 1200, 320, 240, 440, 40);
  const calibration::HeadModel truth(geometry);
  AimConfig c;
  c.law = law;
  c.arrangement = Arrangement::follow_camera;
  const std::vector<AimPart> parts{{1, 40, 10, 20, 20}, {2, -30, -15, 20, 20}, {3, -90, 5, 66, 115}};
  std::vector<AimInput> inputs;
  plc_io::PanTiltPose pose;
  {
    AimController ctl(c, geometry);
    for (int f = 0; f < 10; ++f) {
      AimInput in;
      in.t_s = f / 12.0;
      in.travel_mm = 400.0 * in.t_s;
      in.speed_mm_s = 400.0;
      in.pose = pose;
      in.accepted = parts;
      const auto px = truth.to_pixel(truth.pose(pose.pan_deg, pose.tilt_deg), {40 + in.travel_mm, 10});
      if (px) in.sighting = AimSighting{1, px->x, px->y};
      const auto out = ctl.update(in);
      if (out.command) pose = out.command->target;
      inputs.push_back(in);
    }
  }
  const AimController fresh(c, geometry);  // copied, not constructed, inside the timing
  std::optional<AimController> ctl;
  std::uint64_t commands = 0;
  auto result = time_us([&](int i) {
    if (i % 10 == 0) ctl = fresh;
    const auto out = ctl->update(inputs[static_cast<std::size_t>(i % 10)]);
    commands += out.command ? 1 : 0;
  });
  result["commands"] = commands;
  return result;
}

}  // namespace

int main() {
  nlohmann::json out;
  out["benchmark"] = "aim_controller";
  out["predictive_update"] = bench_law(AimLaw::predictive);
  out["region_division_update"] = bench_law(AimLaw::region_division);
  const calibration::HeadModel head(calibration::down_looking_head(1200, 1200, 320, 240, 440, 40));
  double sink = 0;
  out["aim_at_from_previous_pose"] = time_us([&](int i) {
    const double x = 40.0 + 0.1 * (i % 100);
    const auto a = head.aim_at({x, 10.0}, {5.0, -1.0});
    sink += a ? a->pan_deg : 0;
  });
  cv::Mat R;
  out["baseline_cv_rodrigues"] = time_us([&](int i) {
    cv::Rodrigues(cv::Vec3d(0.1, 0.2 + 1e-4 * i, 0.3), R);
    sink += R.at<double>(0, 0);
  });
  out["budget_us"] = 20.0;
  out["sink"] = sink;
  std::cout << out.dump(2) << "\n";
  return 0;
}
