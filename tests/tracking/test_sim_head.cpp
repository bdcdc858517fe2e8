// The simulator's pan/tilt head (lag, speed and acceleration limits, injected silence) and the
// simulated camera's view from the head's pose.
#include <doctest/doctest.h>

#include <cmath>

#include "calibration/belt_motion.hpp"
#include "calibration/head_geometry.hpp"
#include "cell/sim/line.hpp"
#include "cell/sim/sim_head.hpp"
#include "cell/sim/twins.hpp"

using namespace cell::sim;
using plc_io::ns_from_s;
using plc_io::PanTiltPose;

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

calibration::HeadGeometry geometry() {
  return calibration::down_looking_head(1200, 1200, 320, 240, 440, 40);
}

PanTiltPose pose_at(SimPanTiltHead& h, double t) {
  PanTiltPose p;
  REQUIRE(h.pose(ns_from_s(t), p).ok());
  return p;
}

// Where the down-looking sim head (camera 40 mm below a pivot 440 mm up, pan about the belt's y)
// sees the belt point (x, 0) at pan p, tilt 0: written out, not through HeadModel.
double image_x(double x_mm, double pan_deg) {
  const double p = pan_deg * kDeg;
  const double cx = 40.0 * std::sin(p), cz = 440.0 - 40.0 * std::cos(p);  // camera, above the belt
  const double dx = x_mm - cx;
  const double xc = dx * std::cos(p) - cz * std::sin(p), zc = dx * std::sin(p) + cz * std::cos(p);
  return 320.0 + 1200.0 * xc / zc;
}

}  // namespace

TEST_CASE("the sim head waits out its lag, then accelerates and brakes within its limits") {
  SimHeadConfig c;  // 500 deg/s, 5000 deg/s^2, 20 ms lag
  SimPanTiltHead h(c, geometry());
  REQUIRE(h.open().ok());
  REQUIRE(h.command(0, {{30.0, 0.0}, 0.0, 0.0}).ok());
  CHECK(pose_at(h, 0.019).pan_deg == 0.0);
  // 50 ms into the move: a t^2 / 2 = 6.25 deg (the half-way point 15 deg comes at 77 ms).
  CHECK(pose_at(h, 0.07).pan_deg == doctest::Approx(6.25).epsilon(0.03));
  // A triangle profile: 2 sqrt(30 / 5000) = 155 ms after the lag it is there, and stays.
  CHECK(pose_at(h, 0.2).pan_deg == doctest::Approx(30.0).epsilon(1e-4));
  CHECK(pose_at(h, 0.5).pan_deg == doctest::Approx(30.0).epsilon(1e-4));
}

TEST_CASE("the sim head honours the commanded speed and refuses targets beyond its limits") {
  SimHeadConfig c;
  SimPanTiltHead h(c, geometry());
  REQUIRE(h.open().ok());
  REQUIRE(h.command(0, {{-40.0, 10.0}, 50.0, 20.0}).ok());
  // 0.5 s of motion at 50 deg/s after a 10 ms ramp: 25 - 0.25 deg.
  const PanTiltPose p = pose_at(h, 0.52);
  CHECK(p.pan_deg == doctest::Approx(-24.75).epsilon(0.01));
  CHECK(p.tilt_deg < 10.0);  // 10 deg at 20 deg/s: 0.5 s, plus its ramps
  CHECK(pose_at(h, 0.6).tilt_deg == doctest::Approx(10.0).epsilon(1e-6));
  CHECK(h.command(0, {{50.0, 0.0}, 0, 0}).code == plc_io::IoCode::config);
}

TEST_CASE("a silent sim head times out and holds still until it answers again") {
  SimHeadConfig c;
  c.silent_from_s = 1.0;
  c.silent_for_s = 0.5;
  SimPanTiltHead h(c, geometry());
  REQUIRE(h.open().ok());
  REQUIRE(h.command(ns_from_s(0.99), {{20.0, 0.0}, 0, 0}).ok());
  PanTiltPose p;
  CHECK(h.pose(ns_from_s(1.2), p).code == plc_io::IoCode::timeout);
  CHECK(h.command(ns_from_s(1.2), {{0.0, 0.0}, 0, 0}).code == plc_io::IoCode::timeout);
  CHECK(h.true_pose(ns_from_s(1.4)).pan_deg == 0.0);  // its command took effect at 1.01, silent
  CHECK(pose_at(h, 2.0).pan_deg == doctest::Approx(20.0));
}

TEST_CASE("the simulated camera on the head sees a part where the head's pose puts it") {
  LineConfig lc;
  lc.product = Product::gear;
  lc.parts = 1;
  lc.defect_rate = 0.0;
  Line line(lc);
  const TruthPart& part = line.truth().front();
  const calibration::HeadModel model(geometry());
  for (const double x_mm : {0.0, 60.0, 150.0}) {
    const double travel = x_mm - part.u_mm;
    const auto t = ns_from_s(travel / lc.belt_speed_mm_s);
    // The pose that centres the part's x, then 8 degrees short of it so it sits off centre.
    const double pan = model.aim_at({x_mm, 0.0}, {0, 0})->pan_deg - (x_mm > 0 ? 8.0 : 0.0);
    cv::Mat frame;
    line.render_view(t, model.image_from_belt(model.pose(pan, 0.0)), frame);
    const auto c = calibration::find_part_centroid(frame);
    REQUIRE_MESSAGE(c, "x " << x_mm);
    CHECK_MESSAGE(std::abs(c->x - image_x(x_mm, pan)) < 1.5, "x " << x_mm << " pan " << pan);
    // Across the belt: at tilt 0 the part's y maps through the distance along the optical axis.
    if (x_mm == 0.0) {
      cv::Mat fixed;
      line.render(t, fixed);
      const auto f = calibration::find_part_centroid(fixed);
      REQUIRE(f);
      CHECK(cv::norm(*f - *c) < 0.5);  // at the inspection pose: where the fixed view has it
    }
  }
}

TEST_CASE("the sim camera renders from the head's pose at each exposure") {
  LineConfig lc;
  lc.product = Product::gear;
  lc.parts = 1;
  lc.defect_rate = 0.0;
  Line line(lc);
  plc_io::VirtualClock clock;
  SimHeadConfig hc;
  SimPanTiltHead head(hc, geometry());
  REQUIRE(head.open().ok());
  SimCamera cam(line, clock, {}, {}, &head);
  REQUIRE(cam.open().ok());
  REQUIRE(head.command(0, {{6.0, 0.0}, 0, 0}).ok());  // 20 ms lag + 69 ms: there by 0.1 s
  cell::camera::Frame f;
  REQUIRE(cam.grab(f, ns_from_s(1)).ok());  // exposure 0: the head has not moved yet
  cv::Mat at_rest;
  line.render_view(f.exposure, head.image_from_belt(f.exposure), at_rest);
  REQUIRE(cam.grab(f, ns_from_s(1)).ok());
  CHECK(head.true_pose(f.exposure).pan_deg == doctest::Approx(6.0));  // 0.1 s: arrived
  cv::Mat turned;
  line.render_view(f.exposure, head.image_from_belt(f.exposure), turned);
  // Same exposure, same pose, same scene: the frames differ only by their sensor noise.
  cv::Mat diff;
  cv::absdiff(turned, f.image, diff);
  CHECK(cv::mean(diff)[0] < 4.0);
  cv::absdiff(at_rest, f.image, diff);
  CHECK(cv::mean(diff)[0] > cv::mean(cv::abs(turned - f.image))[0]);
}
