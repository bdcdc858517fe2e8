// Least-squares pose refinement (refine.hpp): converges from a pose off by what the grid search
// leaves, agrees between the scalar and AVX2 kernels, ignores gain and offset, and refuses cleanly.
#include <doctest/doctest.h>

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "kernels.hpp"
#include "refine.hpp"

using namespace cell::vision;
using namespace cell::vision::detail;

namespace {

cv::Mat texture(int w, int h, int seed) {
  cv::setRNGSeed(seed);
  cv::Mat n(h, w, CV_8UC1);
  cv::randu(n, 0, 256);
  cv::Mat f;
  n.convertTo(f, CV_32F);
  cv::GaussianBlur(f, f, cv::Size(0, 0), 2.0);
  cv::normalize(f, f, 20, 235, cv::NORM_MINMAX);
  cv::Mat out;
  f.convertTo(out, CV_8U);
  return out;
}

struct Scene {
  cv::Mat templ, mask, image;
  RefinePose truth;
};

// The centre crop of a texture, placed bilinearly (a renderer that shifts nothing, unlike
// cv::INTER_CUBIC) at the truth pose together with its surroundings.
Scene make_scene(int size, RefinePose truth, int seed = 7) {
  Scene s;
  const cv::Mat master = texture(600, 600, seed);
  const cv::Rect crop(300 - size / 2, 300 - size / 2, size, size);
  s.templ = master(crop).clone();
  s.mask = cv::Mat(s.templ.size(), CV_8UC1, cv::Scalar(0));
  cv::circle(s.mask, cv::Point(size / 2, size / 2), size / 2 - 2, cv::Scalar(255), cv::FILLED);
  const cv::Point2d c(crop.x + (size - 1) / 2.0, crop.y + (size - 1) / 2.0);
  cv::Mat a = cv::getRotationMatrix2D(c, truth.angle_deg, truth.scale);
  a.at<double>(0, 2) += truth.x - c.x;
  a.at<double>(1, 2) += truth.y - c.y;
  cv::warpAffine(master, s.image, a, cv::Size(480, 360), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  s.truth = truth;
  return s;
}

double angle_diff(double a, double b) { return std::abs(std::remainder(a - b, 360.0)); }

}  // namespace

TEST_CASE("refinement converges from the grid's error to the true pose") {
  const Scene s = make_scene(96, {231.37, 170.81, 37.3, 1.0});
  const RefineModel rm = make_refine_model(s.templ, s.mask, false);
  REQUIRE_FALSE(rm.empty());
  CHECK(rm.params == 3);
  const double offsets[][3] = {{0.4, -0.3, 0.8}, {-0.5, 0.5, -1.0}, {0.2, 0.1, 0.3}};
  for (const auto& o : offsets) {
    RefinePose p{s.truth.x + o[0], s.truth.y + o[1], s.truth.angle_deg + o[2], 1.0};
    CAPTURE(o[0]); CAPTURE(o[1]); CAPTURE(o[2]);
    REQUIRE(refine_pose(rm, s.image, p, 1.5, 1.5, best_kernels()));
    CHECK(std::hypot(p.x - s.truth.x, p.y - s.truth.y) < 0.01);
    CHECK(angle_diff(p.angle_deg, s.truth.angle_deg) < 0.01);
    CHECK(p.scale == 1.0);
  }
}

TEST_CASE("the scalar and the AVX2 kernels refine to the same pose") {
  const Kernels* avx2 = avx2_kernels();
  if (!avx2) {
    MESSAGE("skipped: this CPU has no AVX2");
    return;
  }
  const Scene s = make_scene(64, {150.2, 140.7, -121.0, 1.0});
  const RefineModel rm = make_refine_model(s.templ, s.mask, false);
  RefinePose a{s.truth.x + 0.3, s.truth.y - 0.2, s.truth.angle_deg + 0.5, 1.0}, b = a;
  REQUIRE(refine_pose(rm, s.image, a, 1.0, 1.0, scalar_kernels()));
  REQUIRE(refine_pose(rm, s.image, b, 1.0, 1.0, *avx2));
  CHECK(std::hypot(a.x - b.x, a.y - b.y) < 1e-3);
  CHECK(angle_diff(a.angle_deg, b.angle_deg) < 1e-3);
  // The sums themselves, at one pose.
  const float w[6] = {0.8f, 0.6f, 200.3f, -0.6f, 0.8f, 150.6f};
  RefineSums ss, sv;
  scalar_kernels().refine_sums(rm.points(), w, s.image.data, s.image.step[0], ss);
  avx2->refine_sums(rm.points(), w, s.image.data, s.image.step[0], sv);
  CHECK(sv.v == doctest::Approx(ss.v).epsilon(1e-5));
  CHECK(sv.vv == doctest::Approx(ss.vv).epsilon(1e-5));
  CHECK(sv.vt == doctest::Approx(ss.vt).epsilon(1e-5));
  for (int k = 0; k < 3; ++k) CHECK(sv.vsd[k] == doctest::Approx(ss.vsd[k]).epsilon(1e-4));
}

TEST_CASE("with scale as a fourth parameter the refinement finds a part 3% larger") {
  const Scene s = make_scene(80, {240.6, 180.2, 12.0, 1.03});
  const RefineModel rm = make_refine_model(s.templ, s.mask, true);
  REQUIRE(rm.params == 4);
  RefinePose p{s.truth.x - 0.3, s.truth.y + 0.3, s.truth.angle_deg - 0.4, 1.02};
  REQUIRE(refine_pose(rm, s.image, p, 1.0, 1.0, best_kernels()));
  CHECK(std::hypot(p.x - s.truth.x, p.y - s.truth.y) < 0.02);
  CHECK(angle_diff(p.angle_deg, s.truth.angle_deg) < 0.02);
  CHECK(p.scale == doctest::Approx(1.03).epsilon(5e-4));
}

TEST_CASE("a change of gain and offset leaves the refined pose where it was") {
  Scene s = make_scene(96, {201.1, 160.4, -75.5, 1.0});
  const RefineModel rm = make_refine_model(s.templ, s.mask, false);
  RefinePose plain{s.truth.x + 0.3, s.truth.y + 0.3, s.truth.angle_deg + 0.5, 1.0}, dim = plain;
  REQUIRE(refine_pose(rm, s.image, plain, 1.0, 1.0, best_kernels()));
  cv::Mat darker;
  s.image.convertTo(darker, CV_8U, 0.6, 40);
  REQUIRE(refine_pose(rm, darker, dim, 1.0, 1.0, best_kernels()));
  CHECK(std::hypot(plain.x - dim.x, plain.y - dim.y) < 0.01);
  CHECK(angle_diff(plain.angle_deg, dim.angle_deg) < 0.02);
}

TEST_CASE("refinement refuses and leaves the pose alone") {
  const Scene s = make_scene(64, {240.0, 180.0, 0.0, 1.0});
  const RefineModel rm = make_refine_model(s.templ, s.mask, false);
  SUBCASE("a part reaching out of the image") {
    RefinePose p{20.0, 180.0, 0.0, 1.0};
    const RefinePose before = p;
    CHECK_FALSE(refine_pose(rm, s.image, p, 1.0, 1.0, best_kernels()));
    CHECK(p.x == before.x);
    CHECK(p.y == before.y);
  }
  SUBCASE("a start further off than the refinement may move") {
    RefinePose p{242.5, 180.0, 0.0, 1.0};
    CHECK_FALSE(refine_pose(rm, s.image, p, 1.0, 1.0, best_kernels()));
    CHECK(p.x == 242.5);
  }
  SUBCASE("a flat image: no contrast to align") {
    const cv::Mat flat(s.image.size(), CV_8UC1, cv::Scalar(90));
    RefinePose p{240.0, 180.0, 0.0, 1.0};
    CHECK_FALSE(refine_pose(rm, flat, p, 1.0, 1.0, best_kernels()));
  }
  SUBCASE("a flat template builds no refinement") {
    const cv::Mat flat(64, 64, CV_8UC1, cv::Scalar(90));
    CHECK(make_refine_model(flat, cv::Mat(64, 64, CV_8UC1, cv::Scalar(255)), false).empty());
  }
}
