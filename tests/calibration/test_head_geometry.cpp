// The pan/tilt head's geometry: pixels to belt mm with the head turned, aiming, the calibration
// file's head section, and the calibration routine on board views rendered here at known poses.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <numbers>
#include <random>
#include <vector>

#include <opencv2/calib3d.hpp>

#include "board_renderer.hpp"
#include "calibration/belt_frame.hpp"
#include "calibration/calibration.hpp"
#include "calibration/head_calibration.hpp"
#include "calibration/head_geometry.hpp"
#include "calibration/pixel_mapper.hpp"

using namespace calibration;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// The simulated line's head: f = 1200 px, camera 400 mm above the belt, pivot 40 mm above it.
HeadGeometry sim_head() { return down_looking_head(1200, 1200, 320, 240, 440, 40); }

// A head as a real one is mounted: its pan axis a little off the belt's y, the camera turned a
// little on its bracket and off the tilt axis.
HeadGeometry crooked_head() {
  HeadGeometry g = sim_head();
  g.base.rotation_deg = deg_from_rotation(rotation_from_deg({1.5, -2.0, 1.0}) *
                                          rotation_from_deg(g.base.rotation_deg));
  g.base.t_mm += cv::Vec3d(6.0, -4.0, 0.0);
  g.mount.rotation_deg = deg_from_rotation(rotation_from_deg(g.mount.rotation_deg) *
                                           rotation_from_deg({0.8, -0.5, 1.2}));
  g.mount.t_mm += cv::Vec3d(3.0, 0.0, 5.0);
  // The belt frame's origin is where the optical axis meets the belt at pose (0, 0): move the
  // head so that it still is.
  const HeadModel m(g);
  const auto origin = m.to_belt(m.pose(0, 0), {g.cx_px, g.cy_px});
  g.base.t_mm -= cv::Vec3d(origin->x, origin->y, 0.0);
  return g;
}

Intrinsics pinhole(const HeadGeometry& g) {
  Intrinsics k;
  k.present = true;
  k.image_width = 640;
  k.image_height = 480;
  k.fx = g.fx_px, k.fy = g.fy_px, k.cx = g.cx_px, k.cy = g.cy_px;
  return k;
}

}  // namespace

TEST_CASE("at the inspection pose a down-looking head maps pixels exactly as the belt frame does") {
  const HeadGeometry g = sim_head();
  // The example in docs/calibration.md: the base turned -90 degrees about x, the camera back.
  CHECK(cv::norm(g.base.rotation_deg - cv::Vec3d(-90, 0, 0)) < 1e-9);
  CHECK(cv::norm(g.mount.rotation_deg - cv::Vec3d(90, 0, 0)) < 1e-9);
  CHECK(cv::norm(g.mount.t_mm - cv::Vec3d(0, -40, 0)) < 1e-9);
  BeltFrame f;
  f.px_per_mm = 1200.0 / 400.0;
  f.axis_x_px = 320;
  f.axis_y_px = 240;
  const HeadModel m(g);
  const CameraPose pose = m.pose(0, 0);
  for (double x = 0; x <= 640; x += 80)
    for (double y = 0; y <= 480; y += 60) {
      const auto p = m.to_belt(pose, {x, y});
      REQUIRE(p);
      const BeltPointMm q = to_belt_mm(f, x, y);
      CHECK(p->x == doctest::Approx(q.x_mm).epsilon(1e-9));
      CHECK(p->y == doctest::Approx(q.y_mm).epsilon(1e-9));
    }
}

TEST_CASE("aiming a down-looking head matches the closed form of its two rotations") {
  // Camera on the pivot (no bracket offset): the optical axis at (pan, tilt) runs along
  // (cos t sin p, -sin t, cos t cos p), so the belt point (x, y) is centred by
  // pan = atan(x / h), tilt = atan(-y cos(pan) / h).
  const double h = 400.0;
  const HeadModel g(down_looking_head(1200, 1200, 320, 240, h, 0.0));
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> ux(-150, 250), uy(-70, 70);
  for (int i = 0; i < 200; ++i) {
    const cv::Point2d target(ux(rng), uy(rng));
    const auto a = g.aim_at(target, {0, 0});
    REQUIRE_MESSAGE(a, "iteration " << i);
    const double pan = std::atan(target.x / h);
    CHECK_MESSAGE(a->pan_deg == doctest::Approx(pan / kDeg).epsilon(1e-6), "iteration " << i);
    CHECK_MESSAGE(a->tilt_deg == doctest::Approx(std::atan(-target.y * std::cos(pan) / h) / kDeg)
                                     .epsilon(1e-6),
                  "iteration " << i);
  }
}

TEST_CASE("pixels and belt points round-trip at any pose, and aim_at centres the point") {
  const HeadModel g(crooked_head());
  const double cx = g.geometry().cx_px, cy = g.geometry().cy_px;
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> pan(-30, 30), tilt(-15, 15), px(0, 640), py(0, 480);
  for (int i = 0; i < 300; ++i) {
    const double p = pan(rng), t = tilt(rng);
    const CameraPose pose = g.pose(p, t);
    const cv::Point2d pixel(px(rng), py(rng));
    const auto belt = g.to_belt(pose, pixel);
    REQUIRE(belt);
    const auto back = g.to_pixel(pose, *belt);
    REQUIRE(back);
    CHECK_MESSAGE(cv::norm(*back - pixel) < 1e-6, "iteration " << i);
    // The homography agrees with the projection.
    const cv::Vec3d hp = g.image_from_belt(pose) * cv::Vec3d(belt->x, belt->y, 1.0);
    CHECK(std::hypot(hp[0] / hp[2] - pixel.x, hp[1] / hp[2] - pixel.y) < 1e-6);
    const auto a = g.aim_at(*belt, {0, 0});
    REQUIRE_MESSAGE(a, "iteration " << i);
    const auto centred = g.to_pixel(g.pose(a->pan_deg, a->tilt_deg), *belt);
    CHECK(cv::norm(*centred - cv::Point2d(cx, cy)) < 0.01);
    // aim_at_pixel: what is seen at `pixel` now is centred by the same pose.
    const auto b = g.aim_at_pixel({p, t}, pixel);
    REQUIRE(b);
    CHECK(std::abs(b->pan_deg - a->pan_deg) < 1e-4);  // both within 1e-3 px of centred
    CHECK(std::abs(b->tilt_deg - a->tilt_deg) < 1e-4);
  }
}

TEST_CASE("with the head turned, pixels and belt points map as OpenCV projects the belt through the head's chain") {
  // The reference: the chain camera -> belt = Base * Rz(pan) * Rx(tilt) * Mount built here from
  // rotation vectors, inverted into OpenCV's world -> camera pose, and cv::projectPoints.
  const HeadGeometry g = crooked_head();
  const HeadModel m(g);
  const cv::Matx33d K(g.fx_px, 0, g.cx_px, 0, g.fy_px, g.cy_px, 0, 0, 1);
  auto rodrigues = [](cv::Vec3d rvec_deg) {
    cv::Matx33d R;
    cv::Rodrigues(rvec_deg * kDeg, R);
    return R;
  };
  for (const double pan : {-25.0, -10.0, 0.0, 7.5, 20.0})
    for (const double tilt : {-12.0, 0.0, 9.0}) {
      const cv::Matx33d link = rodrigues(g.base.rotation_deg) * rodrigues({0, 0, pan}) * rodrigues({tilt, 0, 0});
      const cv::Matx33d R = link * rodrigues(g.mount.rotation_deg);  // camera -> belt
      const cv::Vec3d centre = g.base.t_mm + link * g.mount.t_mm;
      const cv::Matx33d Rt = R.t();
      cv::Vec3d rvec;
      cv::Rodrigues(Rt, rvec);
      const cv::Vec3d tvec = -(Rt * centre);
      // Dots on the belt around where the camera looks.
      const auto look = m.to_belt(m.pose(pan, tilt), {g.cx_px, g.cy_px});
      REQUIRE(look);
      std::vector<cv::Point3d> dots;
      for (double dx = -60; dx <= 60; dx += 30)
        for (double dy = -40; dy <= 40; dy += 20) dots.emplace_back(look->x + dx, look->y + dy, 0.0);
      std::vector<cv::Point2d> projected;
      cv::projectPoints(dots, rvec, tvec, K, cv::noArray(), projected);
      const CameraPose pose = m.pose(pan, tilt);
      for (std::size_t i = 0; i < dots.size(); ++i) {
        INFO("pan " << pan << ", tilt " << tilt << ", dot " << dots[i]);
        const auto px = m.to_pixel(pose, {dots[i].x, dots[i].y});
        REQUIRE(px);
        CHECK(cv::norm(*px - projected[i]) < 1e-6);  // the same model: agreement to rounding
        const auto belt = m.to_belt(pose, projected[i]);
        REQUIRE(belt);
        CHECK(std::hypot(belt->x - dots[i].x, belt->y - dots[i].y) < 1e-6);
      }
    }
}

TEST_CASE("a pixel mapper with a head maps by pose; without one it ignores the pose") {
  Calibration cal;
  cal.belt_frame.present = true;
  cal.belt_frame.frame.px_per_mm = 3.0;
  const PixelMapper fixed(cal);
  const auto f = fixed.to_belt_mm({400, 300}, 20.0, 5.0);
  REQUIRE(f);
  CHECK(f->x_mm == doctest::Approx(80.0 / 3.0));
  cal.head = sim_head();
  const PixelMapper headed(cal);
  const auto at0 = headed.to_belt_mm({400, 300}, 0.0, 0.0);
  const auto turned = headed.to_belt_mm({320, 240}, 20.0, 0.0);
  REQUIRE(at0);
  REQUIRE(turned);
  CHECK(at0->x_mm == doctest::Approx(80.0 / 3.0));
  // Panned 20 degrees, the image centre sees 440 tan 20 - 40 sin 20 mm downstream... of the
  // pivot's swing: the camera centre is at (40 sin 20, -(440 - 40 cos 20)), the axis at 20 deg.
  const double cz = 440.0 - 40.0 * std::cos(20 * kDeg), cx = 40.0 * std::sin(20 * kDeg);
  CHECK(turned->x_mm == doctest::Approx(cx + cz * std::tan(20 * kDeg)));
  CHECK(turned->y_mm == doctest::Approx(0.0));
}

TEST_CASE("the calibration file keeps the head's geometry and refuses a head over its limit") {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("cell_head_cal_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  Calibration c;
  c.head = crooked_head();
  c.head.residual_px = 0.3;
  c.head.views = 12;
  const fs::path file = dir / "cal.yaml";
  REQUIRE(save_calibration(file, c).empty());
  const auto loaded = load_calibration(file);
  REQUIRE_MESSAGE(loaded, (loaded ? "" : loaded.error().message()));
  const HeadGeometry& h = loaded->head;
  CHECK(h.present);
  CHECK(h.views == 12);
  CHECK(cv::norm(h.base.t_mm - c.head.base.t_mm) < 1e-6);
  CHECK(cv::norm(h.mount.rotation_deg - c.head.mount.rotation_deg) < 1e-6);
  CHECK(cv::norm(h.mount.t_mm - c.head.mount.t_mm) < 1e-6);
  CHECK(h.fx_px == c.head.fx_px);

  std::string text = to_yaml(c);
  const auto at = text.find("residual_px: 0.3");
  REQUIRE(at != std::string::npos);
  text.replace(at, 16, "residual_px: 1.7");
  std::ofstream(dir / "over.yaml") << text;
  const auto over = load_calibration(dir / "over.yaml");
  REQUIRE_FALSE(over);
  CHECK(over.error().key == "head.residual_px");
  CHECK(over.error().message().find("residual limit") != std::string::npos);

  text = to_yaml(c);
  const auto pz = text.find("  pivot_z_mm:");
  text.erase(pz, text.find('\n', pz) - pz + 1);
  std::ofstream(dir / "missing.yaml") << text;
  const auto missing = load_calibration(dir / "missing.yaml");
  REQUIRE_FALSE(missing);
  CHECK(missing.error().key == "head.pivot_z_mm");
  fs::remove_all(dir);
}

namespace {

struct RenderedViews {
  std::vector<HeadView> views;
};

// What the head's camera sees of a board lying on the belt, its corner (0, 0) at (bx, by) mm at
// zero travel, ridden `travel_mm` downstream, with the head at (pan, tilt): drawn by the test's
// own ray caster (board_renderer), not by the code under test.
cv::Mat render_view(const HeadGeometry& truth, const calib_test::RayMap& rays,
                    const BoardSpec& board, double pan, double tilt, double travel_mm,
                    std::uint64_t seed) {
  constexpr double bx = -32.0, by = -20.0;
  // Independent of HeadModel::pose(): the chain written out here with OpenCV's Rodrigues.
  cv::Matx33d B, M;
  cv::Rodrigues(truth.base.rotation_deg * kDeg, B);
  cv::Rodrigues(truth.mount.rotation_deg * kDeg, M);
  cv::Matx33d Rz, Rx;
  cv::Rodrigues(cv::Vec3d(0, 0, pan * kDeg), Rz);
  cv::Rodrigues(cv::Vec3d(tilt * kDeg, 0, 0), Rx);
  const cv::Matx33d L = B * Rz * Rx;
  const cv::Matx33d R = L * M;
  const cv::Vec3d C = truth.base.t_mm + L * truth.mount.t_mm;
  const cv::Matx33d Rt = R.t();
  cv::Vec3d rvec;
  cv::Rodrigues(Rt, rvec);
  const cv::Vec3d tvec = Rt * (cv::Vec3d(bx + travel_mm, by, 0) - C);
  return calib_test::render_board(rays, board, rvec, tvec, 1.5, seed);
}

struct Pose3 {
  double pan, tilt, travel;
};

}  // namespace

TEST_CASE("the head's geometry is recovered from board views rendered at known poses") {
  const HeadGeometry truth = crooked_head();
  calib_test::TrueCamera cam;
  cam.fx = truth.fx_px, cam.fy = truth.fy_px, cam.cx = truth.cx_px, cam.cy = truth.cy_px;
  cam.dist = {0, 0, 0, 0, 0};
  const calib_test::RayMap rays(cam, 2);
  const BoardSpec board{9, 6, 8.0};
  // A cross of small moves with the board still, then the board riding downstream with the head
  // following it (the routine a maintenance engineer runs with the belt jogged between views).
  const std::vector<Pose3> poses{{0, 0, 0},     {5, 0, 0},      {-5, 0, 0},    {0, 4, 0},
                                 {0, -4, 0},    {3, 3, 0},      {-3, -3, 0},   {8.5, 0, 60},
                                 {8.5, 3, 60},  {16.7, 0, 120}, {16.7, -3, 120}, {24, 2, 180},
                                 {24, 0, 180}};
  std::vector<HeadView> views;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    HeadView v;
    v.name = "view" + std::to_string(i);
    v.pan_deg = poses[i].pan;
    v.tilt_deg = poses[i].tilt;
    v.travel_mm = poses[i].travel;
    v.gray = render_view(truth, rays, board, v.pan_deg, v.tilt_deg, v.travel_mm, 100 + i);
    views.push_back(v);
  }
  HeadView blank = views.front();
  blank.name = "blank";
  blank.gray = cv::Mat(480, 640, CV_8UC1, cv::Scalar(90));
  views.push_back(blank);

  const auto res = calibrate_head(views, board, pinhole(truth), Travel::plus_x);
  REQUIRE_MESSAGE(res.error.empty(), res.error);
  REQUIRE(res.refused_views.size() == 1);
  CHECK(res.refused_views[0] == "blank");
  const HeadGeometry& g = res.head;
  const HeadModel mt(truth), mg(g);
  CHECK(g.views == static_cast<int>(poses.size()));
  CHECK(g.residual_px < 0.3);

  // Where the truth and the fit put the same pixel on the belt, over the poses the head uses.
  double worst_mm = 0.0;
  for (double pan = -10; pan <= 30; pan += 5)
    for (double tilt = -8; tilt <= 8; tilt += 4)
      for (double x = 20; x <= 620; x += 100)
        for (double y = 20; y <= 460; y += 110) {
          const auto a = mt.to_belt(mt.pose(pan, tilt), {x, y});
          const auto b = mg.to_belt(mg.pose(pan, tilt), {x, y});
          REQUIRE(a);
          REQUIRE(b);
          worst_mm = std::max(worst_mm, cv::norm(*a - *b));
        }
  const cv::Matx33d Bt = rotation_from_deg(truth.base.rotation_deg);
  const cv::Matx33d Bg = rotation_from_deg(g.base.rotation_deg);
  const double pan_axis_deg =
      std::acos(std::clamp((Bt * cv::Vec3d(0, 0, 1)).dot(Bg * cv::Vec3d(0, 0, 1)), -1.0, 1.0)) / kDeg;
  const double pivot_mm = cv::norm(truth.base.t_mm - g.base.t_mm);
  if (std::getenv("CELL_PRINT_CALIBRATION") != nullptr)
    std::cout << "head: residual " << g.residual_px << " px, worst belt point " << worst_mm
              << " mm, pan axis " << pan_axis_deg << " deg, pivot " << pivot_mm << " mm, mount "
              << cv::norm(truth.mount.t_mm - g.mount.t_mm) << " mm\n";
  CHECK(worst_mm < 0.5);
  CHECK(pan_axis_deg < 0.2);
  CHECK(pivot_mm < 3.0);

  // Without a pan-only pair the axes cannot be started: refused with the reason.
  std::vector<HeadView> diagonal;
  for (const auto& v : views)
    if (v.name == "view0" || v.name == "view5" || v.name == "view6" || v.name == "view8" ||
        v.name == "view10" || v.name == "view11")
      diagonal.push_back(v);
  const auto bad = calibrate_head(diagonal, board, pinhole(truth), Travel::plus_x);
  CHECK_FALSE(bad.head.present);
  CHECK(bad.error.find("differ only in pan") != std::string::npos);
}
