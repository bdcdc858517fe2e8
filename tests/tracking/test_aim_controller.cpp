// The pan/tilt aim controller: target choice, the two laws, inspection first, faults. Literal
// inputs, and closed loops against a head model written here (lag, then speed- and
// acceleration-limited moves), not the simulator's.
#include <doctest/doctest.h>

#include <cmath>
#include <deque>
#include <vector>

#include "calibration/head_geometry.hpp"
#include "cell/tracking/aim_controller.hpp"

using namespace cell::tracking;
using plc_io::PanTiltCommand;
using plc_io::PanTiltPose;

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

// The simulated line's head: f = 1200 px (3 px/mm on the belt), camera 400 mm up, pivot 440 mm.
calibration::HeadGeometry head() { return calibration::down_looking_head(1200, 1200, 320, 240, 440, 40); }

AimConfig config(AimLaw law = AimLaw::predictive) {
  AimConfig c;
  c.law = law;
  return c;
}

// The belt x the sim head's optical axis meets at pan p (tilt 0), written out: the camera swings
// 40 mm below the pivot, its axis leaves at p from the vertical.
double axis_x_mm(double pan_deg) {
  const double p = pan_deg * kDeg;
  return 40.0 * std::sin(p) + (440.0 - 40.0 * std::cos(p)) * std::tan(p);
}

// A head: commands take effect after lag_s; each axis then moves towards its target at most at
// the commanded speed (0 = vmax) and never faster than vmax, accelerating at most amax.
class TestHead {
 public:
  double lag_s = 0.02, vmax = 500.0, amax = 5000.0;

  void command(double t, const PanTiltCommand& c) { queue_.push_back({t + lag_s, c}); }
  PanTiltPose advance_to(double t) {
    constexpr double dt = 1e-4;
    while (now_ + dt <= t + 1e-12) {
      now_ += dt;
      while (!queue_.empty() && queue_.front().first <= now_) {
        const auto& c = queue_.front().second;
        pan_.target = c.target.pan_deg, pan_.speed = c.pan_speed_deg_s;
        tilt_.target = c.target.tilt_deg, tilt_.speed = c.tilt_speed_deg_s;
        queue_.pop_front();
      }
      step(pan_, dt);
      step(tilt_, dt);
    }
    return {pan_.pos, tilt_.pos};
  }

 private:
  struct Axis {
    double pos = 0, vel = 0, target = 0, speed = 0;
  };
  void step(Axis& a, double dt) const {
    const double e = a.target - a.pos;
    const double cap = a.speed > 0 ? std::min(a.speed, vmax) : vmax;
    const double want = std::copysign(std::min(cap, std::sqrt(2.0 * amax * std::abs(e))), e);
    a.vel += std::clamp(want - a.vel, -amax * dt, amax * dt);
    a.pos += a.vel * dt;
    if (std::abs(e) < 1e-4 && std::abs(a.vel) < amax * dt) a.pos = a.target, a.vel = 0;
  }
  double now_ = 0.0;
  Axis pan_, tilt_;
  std::deque<std::pair<double, PanTiltCommand>> queue_;
};

struct LoopResult {
  AimStats stats;
  double max_speed_cmd = 0.0;
  double max_speed_step = 0.0;
  bool targets_in_limits = true;
  std::vector<FollowEnd> ends;
};

// One part on the belt at speed v, seen every frame where the head really looks (plus a sensor
// bias in its belt coordinate of `bias_mm`, which the sightings must correct).
LoopResult run_loop(AimConfig c, double speed_mm_s, double fps, double bias_mm, double seconds) {
  const calibration::HeadModel truth(head());
  AimController ctl(c, head());
  TestHead h;
  LoopResult r;
  const AimPart part{7, 40.0, 12.0, 20.0, 20.0};  // at x = 40 when the run starts
  double last_pan_speed = 0.0;
  for (int f = 0; f < static_cast<int>(seconds * fps); ++f) {
    const double t = f / fps, travel = speed_mm_s * t;
    const PanTiltPose pose = h.advance_to(t);
    AimPart seen_part = part;
    seen_part.u_mm += bias_mm;
    AimInput in;
    in.t_s = t;
    in.travel_mm = travel;
    in.speed_mm_s = speed_mm_s;
    in.pose = pose;
    in.accepted = std::span<const AimPart>(&seen_part, 1);
    const auto px = truth.to_pixel(truth.pose(pose.pan_deg, pose.tilt_deg), {part.u_mm + travel, part.y_mm});
    if (px && px->x >= 0 && px->x < 640 && px->y >= 0 && px->y < 480)
      in.sighting = AimSighting{part.seq, px->x, px->y};
    const AimOutput out = ctl.update(in);
    if (out.ended != FollowEnd::none) r.ends.push_back(out.ended);
    if (out.command) {
      r.targets_in_limits = r.targets_in_limits && c.limits.contains(out.command->target);
      r.max_speed_cmd = std::max(r.max_speed_cmd, out.command->pan_speed_deg_s);
      if (out.state == HeadState::following && c.law == AimLaw::predictive) {
        r.max_speed_step = std::max(r.max_speed_step, std::abs(out.command->pan_speed_deg_s - last_pan_speed));
        last_pan_speed = out.command->pan_speed_deg_s;
      }
      h.command(t, *out.command);
    }
  }
  r.stats = ctl.stats();
  return r;
}

AimInput at_home(double travel, std::span<const AimPart> parts) {
  AimInput in;
  in.t_s = travel / 40.0;
  in.travel_mm = travel;
  in.speed_mm_s = 40.0;
  in.accepted = parts;
  return in;
}

}  // namespace

TEST_CASE("the reach ends where the pan limit points the axis, and the return time is a trapezoid") {
  AimConfig c = config();
  const AimController ctl(c, head());
  CHECK(ctl.reach_end_x_mm() == doctest::Approx(axis_x_mm(45.0)).epsilon(1e-6));
  // 30 deg at 500 deg/s and 5000 deg/s^2 never reaches full speed: 2 sqrt(30 / 5000) + lag.
  CHECK(ctl.return_time_s({30, 0}) == doctest::Approx(2 * std::sqrt(30.0 / 5000.0) + 0.02));
  // 80 deg reaches it: 80 / 500 + 500 / 5000 + lag.
  CHECK(ctl.return_time_s({0, -80}) == doctest::Approx(0.16 + 0.1 + 0.02));
}

TEST_CASE("the default target is the accepted part in view with the longest follow window") {
  const std::vector<AimPart> parts{{1, 60.0, 0.0, 66.0, 115.0},   // downstream, larger
                                   {2, -40.0, 5.0, 20.0, 20.0},   // upstream: longest window
                                   {3, -300.0, 0.0, 90.0, 90.0}};  // not in view
  AimController longest(config(), head());
  const auto a = longest.update(at_home(0.0, parts));
  CHECK(a.state == HeadState::following);
  REQUIRE(a.target_seq);
  CHECK(*a.target_seq == 2);
  REQUIRE(a.command);

  AimConfig seed = config();
  seed.rule = TargetRule::largest;
  AimController largest(seed, head());
  const auto b = largest.update(at_home(0.0, parts));
  REQUIRE(b.target_seq);
  CHECK(*b.target_seq == 1);  // the seed's rule: the largest in view
}

TEST_CASE("with the inspection camera on the head it does not leave when the next part is due") {
  const std::vector<AimPart> parts{{1, 0.0, 0.0, 20.0, 20.0}};
  AimController ctl(config(), head());
  AimInput in = at_home(0.0, parts);
  in.next_entry_travel_mm = 8.0;  // 0.2 s away at 40 mm/s: less than a follow and a return
  const auto a = ctl.update(in);
  CHECK(a.state == HeadState::idle);
  CHECK_FALSE(a.target_seq);
  REQUIRE(a.command);  // the first update sends it home
  CHECK(a.command->target.pan_deg == 0.0);

  in.next_entry_travel_mm.reset();
  in.inspection_pending = true;  // a part in the zone waits for its verdict
  CHECK_FALSE(ctl.update(in).target_seq);

  // A follow camera (fixed inspection camera elsewhere) has no such deadline.
  AimConfig follow = config();
  follow.arrangement = Arrangement::follow_camera;
  AimController cam(follow, head());
  const auto b = cam.update(in);
  CHECK(b.state == HeadState::following);
}

TEST_CASE("a follow ends in time to be home before the next part enters the zone") {
  const calibration::HeadModel truth(head());
  AimController ctl(config(), head());
  TestHead h;
  const AimPart part{5, 40.0, 0.0, 20.0, 20.0};
  const double v = 400.0, fps = 12.0;
  const double entry_travel = 400.0;  // the next part enters when the belt has moved 400 mm
  bool ended_for_inspection = false;
  double home_at_s = -1.0;
  for (int f = 0; f < 24; ++f) {
    const double t = f / fps, travel = v * t;
    const PanTiltPose pose = h.advance_to(t);
    AimInput in;
    in.t_s = t;
    in.travel_mm = travel;
    in.speed_mm_s = v;
    in.pose = pose;
    in.accepted = std::span<const AimPart>(&part, 1);
    in.next_entry_travel_mm = entry_travel;
    const auto px = truth.to_pixel(truth.pose(pose.pan_deg, pose.tilt_deg), {part.u_mm + travel, 0.0});
    if (px) in.sighting = AimSighting{part.seq, px->x, px->y};
    const auto out = ctl.update(in);
    if (f == 0) CHECK(out.state == HeadState::following);
    if (out.ended == FollowEnd::inspection) ended_for_inspection = true;
    if (out.command) h.command(t, *out.command);
  }
  CHECK(ended_for_inspection);
  // Replay the head alone, finely, to see when it came home.
  for (double t = 0; t < 2.0; t += 0.001) {
    const auto p = h.advance_to(t);
    if (t > 0.05 && std::abs(p.pan_deg) < 0.2 && home_at_s < 0) home_at_s = t;
  }
  REQUIRE(home_at_s > 0);
  CHECK(home_at_s <= entry_travel / v - 0.05 + 1e-9);  // home by the entry, with the margin
  CHECK(ctl.stats().ended_for_inspection == 1);
  // The frame that ends the follow shows where the part was over the last interval followed: a
  // follow of 9 frames held inside is 100 %, not 8 of 9 (the interval counted, never measured).
  INFO("inside " << ctl.stats().inside_share() << " of " << ctl.stats().follow_s << " s");
  CHECK(ctl.stats().inside_share() >= 0.95);
}

TEST_CASE("predictive law keeps the part inside the tolerance area at 40 and 400 mm/s") {
  for (const double v : {40.0, 400.0}) {
    AimConfig c = config();
    c.arrangement = Arrangement::follow_camera;  // no deadline: follow to the end of reach
    const double fps = v < 100 ? 10.0 : 12.0;
    const auto r = run_loop(c, v, fps, 4.0, (440.0 - 40.0) / v + 1.0);
    INFO("speed " << v << " mm/s: inside " << r.stats.inside_share() << ", rms "
                  << r.stats.error_rms_px() << " px, max " << r.stats.error_max_px << " px");
    CHECK(r.stats.follows == 1);
    CHECK(r.stats.followed_to_end_of_reach == 1);
    CHECK(r.stats.inside_share() >= 0.95);
    CHECK(r.stats.error_max_px < 160.0);
    CHECK(r.targets_in_limits);
    CHECK(r.max_speed_cmd <= c.limits.max_speed_deg_s);
    CHECK(r.max_speed_step <= c.limits.max_accel_deg_s2 / fps + 1e-9);
  }
}

TEST_CASE("region division holds in the tolerance area and moves one cell at a time") {
  const calibration::HeadModel m(head());
  AimController ctl(config(AimLaw::region_division), head());
  const std::vector<AimPart> parts{{4, 20.0, 0.0, 20.0, 20.0}};  // x = 20 mm: 60 px right of centre
  AimInput in = at_home(0.0, parts);
  in.sighting = AimSighting{4, 380.0, 240.0};  // inside: |60| <= 80
  auto out = ctl.update(in);
  CHECK(out.state == HeadState::following);
  CHECK(out.inside_tolerance);
  CHECK_FALSE(out.command);  // holds

  in.t_s += 0.1;
  in.sighting = AimSighting{4, 600.0, 240.0};  // in an active area, right
  out = ctl.update(in);
  REQUIRE(out.command);
  CHECK_FALSE(out.inside_tolerance);
  // 280 px right: the rectangle two widths (2 x 160 px) right of the tolerance area, centred at
  // x = 640 px; the move brings it to the image centre.
  const auto cell_centre = m.to_belt(m.pose(0, 0), {640.0, 240.0});
  const PanTiltPose to = out.command->target;
  const auto centred = m.to_pixel(m.pose(to.pan_deg, to.tilt_deg), *cell_centre);
  CHECK(centred->x == doctest::Approx(320.0).epsilon(1e-4));
  CHECK(centred->y == doctest::Approx(240.0).epsilon(1e-4));
  CHECK(axis_x_mm(to.pan_deg) == doctest::Approx(320.0 / 3.0).epsilon(1e-4));

  in.t_s += 0.1;
  in.pose = {2.0, 0.0};  // still on its way: no new decision
  in.sighting = AimSighting{4, 600.0, 240.0};
  CHECK_FALSE(ctl.update(in).command);
}

TEST_CASE("region division follows to the end of reach at the seed's 40 mm/s") {
  AimConfig c = config(AimLaw::region_division);
  c.arrangement = Arrangement::follow_camera;
  const auto r = run_loop(c, 40.0, 10.0, 0.0, 11.0);
  CHECK(r.stats.followed_to_end_of_reach == 1);
  CHECK(r.targets_in_limits);
  // Discrete moves: the part leaves the tolerance area between them, but never the frame.
  CHECK(r.stats.error_max_px < 320.0);
  CHECK(r.stats.inside_share() > 0.5);
}

TEST_CASE("a head that does not answer is a fault: the follow ends, home is sent when it answers") {
  const std::vector<AimPart> parts{{9, 0.0, 0.0, 20.0, 20.0}};
  AimController ctl(config(), head());
  AimInput in = at_home(0.0, parts);
  REQUIRE(ctl.update(in).state == HeadState::following);
  in.t_s += 0.1;
  in.head_ok = false;
  const auto f = ctl.update(in);
  CHECK(f.state == HeadState::fault);
  CHECK(f.ended == FollowEnd::fault);
  CHECK_FALSE(f.command);
  in.t_s += 0.1;
  in.head_ok = true;
  in.inspection_pending = true;
  in.pose = {10.0, 0.0};
  const auto back = ctl.update(in);
  CHECK(back.state == HeadState::returning);
  REQUIRE(back.command);
  CHECK(back.command->target.pan_deg == 0.0);
}

TEST_CASE("a followed part that is no longer listed, or not seen for too long, is given up") {
  std::vector<AimPart> parts{{3, 0.0, 0.0, 20.0, 20.0}};
  AimController ctl(config(), head());
  AimInput in = at_home(0.0, parts);
  REQUIRE(ctl.update(in).target_seq);
  in.t_s += 0.1;
  in.accepted = {};
  const auto out = ctl.update(in);
  CHECK(out.ended == FollowEnd::lost);
  CHECK(ctl.stats().lost == 1);

  AimController blind(config(), head());
  AimInput b = at_home(0.0, parts);
  b.accepted = parts;
  REQUIRE(blind.update(b).target_seq);
  b.t_s += 1.5;  // never sighted since it was chosen
  CHECK(blind.update(b).ended == FollowEnd::lost);
}
