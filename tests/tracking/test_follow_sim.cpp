// The aim controller in a closed loop with the simulator's head and the simulated camera's view
// from it: the followed part is found in each rendered frame (Otsu in a window around where it
// should be, its centroid), that sighting goes back to the controller, the controller commands
// the head. Gears on the belt at the seed's 40 mm/s and at 400 mm/s.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdlib>
#include <iostream>
#include <optional>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "calibration/head_geometry.hpp"
#include "cell/sim/line.hpp"
#include "cell/sim/sim_head.hpp"
#include "cell/tracking/aim_controller.hpp"

using namespace cell::tracking;
using cell::sim::Line;
using cell::sim::LineConfig;

namespace {

calibration::HeadGeometry geometry() {
  return calibration::down_looking_head(1200, 1200, 320, 240, 440, 40);
}

// The part's centre in the frame: Otsu inside a window around where it should be, the centroid
// of what is brighter than the belt. nullopt when the window is off the frame or empty.
std::optional<cv::Point2d> find_near(const cv::Mat& frame, cv::Point2d around, int half_px) {
  const cv::Rect want(static_cast<int>(around.x) - half_px, static_cast<int>(around.y) - half_px,
                      2 * half_px, 2 * half_px);
  const cv::Rect win = want & cv::Rect(0, 0, frame.cols, frame.rows);
  if (win.area() < want.area() / 2) return std::nullopt;
  cv::Mat mask;
  cv::threshold(frame(win), mask, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
  const cv::Moments m = cv::moments(mask, true);
  if (m.m00 < 50) return std::nullopt;
  return cv::Point2d(win.x + m.m10 / m.m00, win.y + m.m01 / m.m00);
}

struct SimRun {
  AimStats stats;
  int frames = 0;
  int sightings = 0;
  // Per part: frames in which it was wholly in the fixed view with the head at home.
  std::vector<int> home_views;
};

SimRun run(AimLaw law, Arrangement arrangement, double speed_mm_s) {
  LineConfig lc;
  lc.product = cell::sim::Product::gear;
  lc.parts = 6;
  lc.defect_rate = 0.0;
  lc.belt_speed_mm_s = speed_mm_s;
  lc.seed = 5;
  Line line(lc);
  const double fps = line.frame_rate_hz();
  const double half_view_mm = cell::sim::field_of_view_x_mm(lc) / 2.0;
  AimConfig c;
  c.law = law;
  c.arrangement = arrangement;
  cell::sim::SimHeadConfig hc;
  cell::sim::SimPanTiltHead head(hc, geometry());
  REQUIRE(head.open().ok());
  AimController ctl(c, geometry());
  const calibration::HeadModel model(geometry());
  SimRun r;
  r.home_views.assign(line.truth().size(), 0);
  cv::Mat frame;
  std::optional<std::uint64_t> following;
  // Until the last part has passed the end of the head's reach.
  const auto& last = line.truth().back();
  const auto end = plc_io::ns_from_s((ctl.reach_end_x_mm() + 20.0 - (last.u_mm - last.length_mm / 2.0)) / speed_mm_s);
  for (int k = 0;; ++k) {
    const auto t = static_cast<plc_io::TimeNs>(std::llround(k * 1e9 / fps));
    if (t > end) break;
    const double travel = line.travel_mm(t);
    plc_io::PanTiltPose pose;
    REQUIRE(head.pose(t, pose).ok());
    line.render_view(t, head.image_from_belt(t), frame);
    AimInput in;
    in.t_s = plc_io::s_from_ns(t);
    in.travel_mm = travel;
    in.speed_mm_s = speed_mm_s;
    in.pose = pose;
    const bool home = std::abs(pose.pan_deg) < c.settle_deg && std::abs(pose.tilt_deg) < c.settle_deg;
    std::vector<AimPart> accepted;
    std::optional<double> next_entry;
    for (const auto& p : line.truth()) {
      const double x = p.u_mm + travel, lead = x + p.length_mm / 2.0, trail = x - p.length_mm / 2.0;
      const bool whole = trail > -half_view_mm && lead < half_view_mm;
      if (home && whole) ++r.home_views[p.index];
      // Judged after three whole views at home; until then it keeps the head at home.
      if (r.home_views[p.index] >= 3 || arrangement == Arrangement::follow_camera) {
        if (x > -half_view_mm + 40) accepted.push_back({p.index, p.u_mm, p.y_mm, p.length_mm, p.length_mm});
      } else if (lead > -half_view_mm) {
        in.inspection_pending = true;
      } else if (!next_entry) {
        next_entry = -half_view_mm - (p.u_mm + p.length_mm / 2.0);  // travel at its entry
      }
    }
    in.accepted = accepted;
    in.next_entry_travel_mm = next_entry;
    // The part being followed, looked for around where it is (truth, through the head's pose).
    if (following) {
      const auto& p = line.truth()[*following];
      const auto px = model.to_pixel(model.pose(pose.pan_deg, pose.tilt_deg), {p.u_mm + travel, p.y_mm});
      if (px) {
        if (const auto seen = find_near(frame, *px, 45)) {
          in.sighting = AimSighting{*following, seen->x, seen->y};
          ++r.sightings;
        }
      }
    }
    const AimOutput out = ctl.update(in);
    if (std::getenv("CELL_TRACE_TRACKING") != nullptr)
      std::cout << in.t_s << " pose " << pose.pan_deg << " " << to_string(out.state) << " seq "
                << (out.target_seq ? static_cast<long>(*out.target_seq) : -1L) << " err "
                << (out.error_x_px ? *out.error_x_px : 0.0) << " seen "
                << (in.sighting ? in.sighting->x_px : -1.0) << " ended " << to_string(out.ended) << "\n";
    following = out.target_seq;
    if (out.command) REQUIRE(head.command(t, *out.command).ok());
    ++r.frames;
  }
  r.stats = ctl.stats();
  return r;
}

}  // namespace

TEST_CASE("followed gears stay inside the tolerance area with the predictive law, at 40 and 400 mm/s") {
  for (const double v : {40.0, 400.0}) {
    for (const AimLaw law : {AimLaw::predictive, AimLaw::region_division}) {
      const SimRun r = run(law, Arrangement::follow_camera, v);
      const AimStats& s = r.stats;
      if (std::getenv("CELL_PRINT_TRACKING") != nullptr)
        std::cout << "follow camera, " << to_string(law) << ", " << v << " mm/s: frames " << r.frames
                  << ", follows " << s.follows << ", to end of reach " << s.followed_to_end_of_reach
                  << ", follow " << s.follow_s << " s, inside " << 100.0 * s.inside_share()
                  << " %, error rms " << s.error_rms_px() << " px, max " << s.error_max_px
                  << " px, sightings " << r.sightings << "\n";
      INFO(to_string(law) << " at " << v << " mm/s: inside " << s.inside_share() << ", rms "
                          << s.error_rms_px() << " px");
      CHECK(s.follows >= 1);
      CHECK(s.lost == 0);
      CHECK(s.followed_to_end_of_reach == s.follows);
      CHECK(r.sightings > 0);
      if (law == AimLaw::predictive) {
        CHECK(s.inside_share() >= 0.95);
      } else {
        CHECK(s.error_max_px < 320.0);  // discrete moves: off centre between them, never out of view
      }
    }
  }
}

TEST_CASE("with the inspection camera on the head every part gets its views at home") {
  for (const double v : {40.0, 400.0}) {
    const SimRun r = run(AimLaw::predictive, Arrangement::inspection_on_head, v);
    if (std::getenv("CELL_PRINT_TRACKING") != nullptr) {
      std::cout << "inspection on head, predictive, " << v << " mm/s: follows " << r.stats.follows
                << ", ended for inspection " << r.stats.ended_for_inspection << ", to end of reach "
                << r.stats.followed_to_end_of_reach << ", follow " << r.stats.follow_s << " s, inside "
                << 100.0 * r.stats.inside_share() << " %, views at home:";
      for (int n : r.home_views) std::cout << " " << n;
      std::cout << "\n";
    }
    for (std::size_t i = 0; i < r.home_views.size(); ++i)
      CHECK_MESSAGE(r.home_views[i] >= 3, "part " << i << " at " << v << " mm/s");
    CHECK(r.stats.lost == 0);
  }
}
