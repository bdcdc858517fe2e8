// Search: scenes made by rotating and shifting a textured template by known amounts.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdlib>
#include <numbers>
#include <random>

#include <opencv2/imgproc.hpp>

#include "cell/vision/match.hpp"

using namespace cell::vision;

namespace {

// Smooth random texture (blurred uniform noise, contrast stretched).
cv::Mat texture(int w, int h, int seed, double sigma = 2.0) {
  cv::setRNGSeed(seed);
  cv::Mat n(h, w, CV_8UC1);
  cv::randu(n, 0, 256);
  cv::Mat f;
  n.convertTo(f, CV_32F);
  cv::GaussianBlur(f, f, cv::Size(0, 0), sigma);
  cv::normalize(f, f, 20, 235, cv::NORM_MINMAX);
  cv::Mat out;
  f.convertTo(out, CV_8U);
  return out;
}

struct Pose {
  double x, y, angle;
};

// Renders master (whose region `crop` is the template) into `scene` so that the template centre
// lands on (pose.x, pose.y) rotated by pose.angle. Pixels outside the template's rotated
// footprint are left alone unless `whole` (then the master's surroundings come along).
// Bilinear, not cv::INTER_CUBIC: OpenCV's cubic (a = -0.75) shifts this texture by up to 0.045 px
// at a quarter-pixel phase (measured against an a = -0.5 cubic and a bilinear rendering, which
// agree within 0.002 px), which near 0 or 90 degrees adds up to a 0.09 degree turn across a 64 px
// template: the ruler would be off by nearly the tolerance it checks.
void render(const cv::Mat& master, const cv::Rect& crop, const Pose& pose, cv::Mat& scene, bool whole) {
  const cv::Point2d c(crop.x + (crop.width - 1) / 2.0, crop.y + (crop.height - 1) / 2.0);
  cv::Mat a = cv::getRotationMatrix2D(c, pose.angle, 1.0);
  a.at<double>(0, 2) += pose.x - c.x;
  a.at<double>(1, 2) += pose.y - c.y;
  cv::Mat warped;
  cv::warpAffine(master, warped, a, scene.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  if (whole) {
    warped.copyTo(scene);
    return;
  }
  cv::Mat fp(master.size(), CV_8UC1, cv::Scalar(0)), fpw;
  fp(crop).setTo(255);
  cv::warpAffine(fp, fpw, a, scene.size(), cv::INTER_NEAREST);
  warped.copyTo(scene, fpw);
}

double angle_diff(double a, double b) {
  double d = std::fmod(a - b, 360.0);
  if (d > 180) d -= 360;
  if (d < -180) d += 360;
  return std::abs(d);
}

void add_noise(cv::Mat& img, double sigma, int seed) {
  cv::setRNGSeed(seed);
  cv::Mat n(img.size(), CV_16SC1);
  cv::randn(n, 0, sigma);
  cv::Mat s;
  img.convertTo(s, CV_16S);
  s += n;
  s.convertTo(img, CV_8U);
}

// Ten scenes per size by default (60 in all, under a second); CELL_VISION_TRIALS=N for a long run.
int trials_per_size() {
  const char* e = std::getenv("CELL_VISION_TRIALS");
  return e ? std::max(1, std::atoi(e)) : 10;
}

}  // namespace

TEST_CASE("rotated and shifted textured templates 48..200 px are found within 0.1 px and 0.1 deg over +-180") {
  std::mt19937 rng(2024);
  const int sizes[] = {48, 64, 96, 128, 160, 200};
  double worst_px = 0, worst_deg = 0;
  int trials = 0;
  for (int size : sizes) {
    const cv::Mat master = texture(700, 700, size);
    const cv::Rect crop(350 - size / 2, 350 - size / 2, size, size);
    const cv::Mat templ = master(crop).clone();
    const MatchModel model = MatchModel::train(templ, cv::Mat(), ModelParams{});
    Searcher searcher;
    for (int k = 0; k < trials_per_size(); ++k) {
      const cv::Size ss = size > 128 ? cv::Size(480, 400) : cv::Size(400, 320);
      std::uniform_real_distribution<double> ux(size * 0.75, ss.width - size * 0.75), uy(size * 0.75, ss.height - size * 0.75);
      std::uniform_real_distribution<double> ua(-180.0, 180.0);
      const Pose truth{ux(rng), uy(rng), ua(rng)};
      cv::Mat scene(ss, CV_8UC1);
      render(master, crop, truth, scene, true);
      add_noise(scene, 2.0, k);
      const std::vector<Match> found = searcher.find(model, scene, SearchParams{});
      CAPTURE(size); CAPTURE(truth.x); CAPTURE(truth.y); CAPTURE(truth.angle);
      REQUIRE(found.size() == 1);
      const double dp = std::hypot(found[0].center_px.x - truth.x, found[0].center_px.y - truth.y);
      const double da = angle_diff(found[0].angle_deg, truth.angle);
      CAPTURE(found[0].center_px.x); CAPTURE(found[0].center_px.y); CAPTURE(found[0].angle_deg); CAPTURE(found[0].score);
      CHECK(dp < 0.1);
      CHECK(da < 0.1);
      CHECK(found[0].score > 0.8);
      if (std::getenv("CELL_VISION_VERBOSE")) MESSAGE(size << " " << dp << " " << da);
      worst_px = std::max(worst_px, dp);
      worst_deg = std::max(worst_deg, da);
      ++trials;
    }
  }
  MESSAGE("trials " << trials << ", worst position error " << worst_px << " px, worst angle error " << worst_deg << " deg");
}

// The correlation that decides between overlapping matches (Match::fit_score): every care pixel of
// the template against the scene sampled bilinearly at the reported pose, here in double by the
// test itself; also for a part whose template reaches within two pixels of the right edge.
double care_ncc_reference(const cv::Mat& templ, const cv::Mat& mask, const cv::Mat& scene, const Match& m) {
  const double ctx = (templ.cols - 1) / 2.0, cty = (templ.rows - 1) / 2.0;
  const double c = std::cos(m.angle_deg * CV_PI / 180) * m.scale, s = std::sin(m.angle_deg * CV_PI / 180) * m.scale;
  double n = 0, st = 0, stt = 0, si = 0, sii = 0, sti = 0;
  for (int y = 0; y < templ.rows; ++y)
    for (int x = 0; x < templ.cols; ++x) {
      if (mask.at<uchar>(y, x) == 0) continue;
      const double ix = m.center_px.x + c * (x - ctx) + s * (y - cty), iy = m.center_px.y - s * (x - ctx) + c * (y - cty);
      const int x0 = static_cast<int>(std::floor(ix)), y0 = static_cast<int>(std::floor(iy));
      const double ax = ix - x0, ay = iy - y0;
      const double v = (1 - ay) * ((1 - ax) * scene.at<uchar>(y0, x0) + ax * scene.at<uchar>(y0, x0 + 1)) +
                       ay * ((1 - ax) * scene.at<uchar>(y0 + 1, x0) + ax * scene.at<uchar>(y0 + 1, x0 + 1));
      const double t = templ.at<uchar>(y, x);
      n += 1, st += t, stt += t * t, si += v, sii += v * v, sti += t * v;
    }
  return (sti - st * si / n) / std::sqrt((stt - st * st / n) * (sii - si * si / n));
}

TEST_CASE("fit_score is the care pixels' correlation at the reported pose, in the image and at its edge") {
  const int size = 64;
  const cv::Mat master = texture(500, 500, 5);
  const cv::Rect crop(250 - size / 2, 250 - size / 2, size, size);
  const cv::Mat templ = master(crop).clone();
  cv::Mat mask(size, size, CV_8UC1, cv::Scalar(0));
  cv::circle(mask, cv::Point(size / 2, size / 2), size / 2 - 2, cv::Scalar(255), cv::FILLED);
  const MatchModel model = MatchModel::train(templ, mask, ModelParams{});
  Searcher searcher;
  // The disc's rightmost care pixel (30.5 px right of the centre) lands 1.5 px from the image's last
  // column in the second scene: the vector kernel's four-byte reads would pass the edge there.
  for (const Pose truth : {Pose{200.3, 160.6, 33.0}, Pose{399 - 1.5 - 30.5, 150.2, 0.0}}) {
    cv::Mat scene(320, 400, CV_8UC1);
    render(master, crop, truth, scene, true);
    add_noise(scene, 2.0, 3);
    const std::vector<Match> found = searcher.find(model, scene, SearchParams{});
    CAPTURE(truth.x);
    REQUIRE(found.size() == 1);
    CHECK(std::hypot(found[0].center_px.x - truth.x, found[0].center_px.y - truth.y) < 0.2);
    CHECK(found[0].fit_score == doctest::Approx(care_ncc_reference(templ, mask, scene, found[0])).epsilon(1e-4));
    CHECK(found[0].fit_score > 0.9);
  }
}

TEST_CASE("a disc whose care pixels lie in the image is found at each border and corner though its box reaches out") {
  // A 100 px square template whose care pixels are a 60 px disc: turned 45 deg its box is 141 px,
  // 70 px from the centre, while every care pixel is within 30 px of it.
  const int size = 100;
  const cv::Mat master = texture(600, 600, 8);
  const cv::Rect crop(300 - size / 2, 300 - size / 2, size, size);
  const cv::Mat templ = master(crop).clone();
  cv::Mat mask(size, size, CV_8UC1, cv::Scalar(0));
  cv::circle(mask, cv::Point(size / 2, size / 2), 30, cv::Scalar(255), cv::FILLED);
  const MatchModel model = MatchModel::train(templ, mask, ModelParams{});
  Searcher searcher;
  const cv::Size frame(360, 280);
  const double in = 33.2;  // centre from the edge: the disc (30.5 px with its rim) 2.7 px inside
  int n = 0;
  for (const cv::Point2d c : {cv::Point2d(in, 140.4), cv::Point2d(frame.width - 1 - in, 131.7), cv::Point2d(170.3, in),
                              cv::Point2d(181.6, frame.height - 1 - in), cv::Point2d(in, in),
                              cv::Point2d(frame.width - 1 - in, frame.height - 1 - in)})
    for (double angle : {0.0, 45.0, -120.0}) {
      const Pose truth{c.x, c.y, angle};
      cv::Mat scene = texture(frame.width, frame.height, 40 + n++);
      render(master, crop, truth, scene, false);
      add_noise(scene, 2.0, n);
      const std::vector<Match> found = searcher.find(model, scene, SearchParams{});
      CAPTURE(truth.x); CAPTURE(truth.y); CAPTURE(angle);
      REQUIRE(found.size() == 1);
      CHECK(std::hypot(found[0].center_px.x - truth.x, found[0].center_px.y - truth.y) < 0.2);
      CHECK(angle_diff(found[0].angle_deg, angle) < 0.2);
      CHECK(found[0].score > 0.9);
    }
  // Cut by the edge (its centre 20 px from it), the disc is not found at its place: a pose is
  // scored only where all its care pixels lie in the image.
  cv::Mat scene = texture(frame.width, frame.height, 90);
  render(master, crop, Pose{20.0, 140.0, 10.0}, scene, false);
  for (const Match& m : searcher.find(model, scene, SearchParams{})) CHECK(std::hypot(m.center_px.x - 20.0, m.center_px.y - 140.0) > 5);
}

TEST_CASE("several instances, touching or at different angles, are each found once") {
  const int size = 64;
  const cv::Mat master = texture(400, 400, 77);
  const cv::Rect crop(200 - size / 2, 200 - size / 2, size, size);
  const cv::Mat templ = master(crop).clone();
  const MatchModel model = MatchModel::train(templ, cv::Mat(), ModelParams{});
  cv::Mat scene = texture(640, 480, 5, 1.0);  // a different texture as the belt
  // Two touching side by side (same angle), one touching the second below it, two rotated apart.
  const std::vector<Pose> truth = {{150.3, 120.0, 0}, {150.3 + size, 120.0, 0}, {214.3, 120.0 + size, 90},
                                   {450.6, 300.2, 37.5}, {300.0, 380.4, -151.2}};
  for (const Pose& p : truth) render(master, crop, p, scene, false);
  SearchParams sp;
  sp.max_matches = 10;
  sp.min_score = 0.7;
  Searcher searcher;
  const std::vector<Match> found = searcher.find(model, scene, sp);
  CHECK(found.size() == truth.size());
  for (const Pose& p : truth) {
    int hits = 0;
    for (const Match& m : found)
      if (std::hypot(m.center_px.x - p.x, m.center_px.y - p.y) < 1.0 && angle_diff(m.angle_deg, p.angle) < 0.5) ++hits;
    CAPTURE(p.x); CAPTURE(p.y); CAPTURE(p.angle);
    CHECK(hits == 1);
  }
}

TEST_CASE("ROI, angle range, L1/L2 methods and the work budget") {
  const int size = 64;
  const cv::Mat master = texture(400, 400, 11);
  const cv::Rect crop(200 - size / 2, 200 - size / 2, size, size);
  const cv::Mat templ = master(crop).clone();
  cv::Mat scene = texture(480, 360, 6, 1.0);
  render(master, crop, {120.2, 150.7, 20.0}, scene, false);
  render(master, crop, {350.5, 200.1, -25.0}, scene, false);

  SUBCASE("the ROI keeps only the part centred inside it") {
    const MatchModel model = MatchModel::train(templ, cv::Mat(), ModelParams{});
    SearchParams sp;
    sp.max_matches = 5;
    sp.roi = cv::Rect(250, 100, 200, 200);
    Searcher s;
    const auto found = s.find(model, scene, sp);
    REQUIRE(found.size() == 1);
    CHECK(std::abs(found[0].center_px.x - 350.5) < 0.2);
    CHECK(std::abs(found[0].angle_deg + 25.0) < 0.2);
  }
  SUBCASE("an angle range excludes parts outside it") {
    ModelParams mp;
    mp.angle_min_deg = 0;
    mp.angle_max_deg = 45;
    const MatchModel model = MatchModel::train(templ, cv::Mat(), mp);
    SearchParams sp;
    sp.max_matches = 5;
    sp.min_score = 0.8;
    Searcher s;
    const auto found = s.find(model, scene, sp);
    REQUIRE(found.size() == 1);
    CHECK(std::abs(found[0].angle_deg - 20.0) < 0.2);
  }
  SUBCASE("L1 and L2 locate the parts too") {
    for (ScoreMethod m : {ScoreMethod::l1, ScoreMethod::l2}) {
      ModelParams mp;
      mp.method = m;
      const MatchModel model = MatchModel::train(templ, cv::Mat(), mp);
      SearchParams sp;
      sp.max_matches = 2;
      sp.min_score = 0.6;
      Searcher s;
      const auto found = s.find(model, scene, sp);
      REQUIRE(found.size() == 2);
      for (const Match& f : found) {
        const bool a = std::hypot(f.center_px.x - 120.2, f.center_px.y - 150.7) < 0.3;
        const bool b = std::hypot(f.center_px.x - 350.5, f.center_px.y - 200.1) < 0.3;
        CHECK((a || b));
      }
    }
  }
  SUBCASE("a small work budget stops the search and says so") {
    const MatchModel model = MatchModel::train(templ, cv::Mat(), ModelParams{});
    SearchParams sp;
    sp.work_budget = 1000;
    Searcher s;
    const auto found = s.find(model, scene, sp);
    CHECK(s.last_stats().budget_exhausted);
    CHECK(found.empty());
    sp.work_budget = 0;
    CHECK(s.find(model, scene, sp).size() == 1);
    CHECK_FALSE(s.last_stats().budget_exhausted);
  }
}

TEST_CASE("scale range: a part 15% larger is found with its scale") {
  const int size = 64;
  const cv::Mat master = texture(500, 500, 21, 3.0);
  const cv::Rect crop(250 - size / 2, 250 - size / 2, size, size);
  const cv::Mat templ = master(crop).clone();
  const double truth_scale = 1.15, angle = 33.0;
  const cv::Point2d c(crop.x + (size - 1) / 2.0, crop.y + (size - 1) / 2.0), p(240.4, 180.6);
  cv::Mat a = cv::getRotationMatrix2D(c, angle, truth_scale);
  a.at<double>(0, 2) += p.x - c.x;
  a.at<double>(1, 2) += p.y - c.y;
  cv::Mat scene;
  cv::warpAffine(master, scene, a, cv::Size(480, 360), cv::INTER_CUBIC, cv::BORDER_REFLECT);
  ModelParams mp;
  mp.scale_min = 0.9;
  mp.scale_max = 1.25;
  const MatchModel model = MatchModel::train(templ, cv::Mat(), mp);
  Searcher s;
  const auto found = s.find(model, scene, SearchParams{});
  REQUIRE(found.size() == 1);
  CHECK(std::hypot(found[0].center_px.x - p.x, found[0].center_px.y - p.y) < 0.5);
  CHECK(angle_diff(found[0].angle_deg, angle) < 0.5);
  CHECK(std::abs(found[0].scale - truth_scale) < 0.01);
}

TEST_CASE("a warm search allocates no new model state and returns the same result") {
  const cv::Mat master = texture(400, 400, 31);
  const cv::Mat templ = master(cv::Rect(168, 168, 64, 64)).clone();
  const MatchModel model = MatchModel::train(templ, cv::Mat(), ModelParams{});
  const std::size_t bytes = model.memory_bytes();
  cv::Mat scene;
  render(master, cv::Rect(168, 168, 64, 64), {200.5, 150.25, 60.0}, scene = cv::Mat(320, 400, CV_8UC1, cv::Scalar(0)), true);
  Searcher s;
  std::vector<Match> a, b;
  s.find(model, scene, SearchParams{}, a);
  s.find(model, scene, SearchParams{}, b);
  REQUIRE(a.size() == 1);
  REQUIRE(b.size() == 1);
  CHECK(a[0].center_px == b[0].center_px);
  CHECK(a[0].angle_deg == b[0].angle_deg);
  CHECK(model.memory_bytes() == bytes);
}

TEST_CASE("train rejects bad input") {
  cv::Mat t(32, 32, CV_8UC1, cv::Scalar(0));
  CHECK_THROWS_AS(MatchModel::train(cv::Mat(4, 4, CV_8UC1), cv::Mat(), ModelParams{}), std::invalid_argument);
  CHECK_THROWS_AS(MatchModel::train(cv::Mat(32, 32, CV_32F), cv::Mat(), ModelParams{}), std::invalid_argument);
  CHECK_THROWS_AS(MatchModel::train(t, cv::Mat(16, 16, CV_8UC1), ModelParams{}), std::invalid_argument);
  CHECK_THROWS_AS(MatchModel::train(t, cv::Mat(32, 32, CV_8UC1, cv::Scalar(0)), ModelParams{}), std::invalid_argument);
  ModelParams bad;
  bad.scale_min = 0;
  CHECK_THROWS_AS(MatchModel::train(t, cv::Mat(), bad), std::invalid_argument);
}

TEST_CASE("frames smaller than the template, empty ROIs and empty models find nothing") {
  const cv::Mat master = texture(300, 300, 41);
  const cv::Mat templ = master(cv::Rect(100, 100, 64, 64)).clone();
  const MatchModel model = MatchModel::train(templ, cv::Mat(), ModelParams{});
  Searcher s;
  CHECK(s.find(model, master(cv::Rect(0, 0, 40, 40)).clone(), SearchParams{}).empty());
  SearchParams outside;
  outside.roi = cv::Rect(1000, 1000, 10, 10);
  CHECK(s.find(model, master, outside).empty());
  CHECK(s.find(MatchModel{}, master, SearchParams{}).empty());
  // And the same searcher still works afterwards (scratch re-sized, not corrupted).
  const auto found = s.find(model, master, SearchParams{});
  REQUIRE(found.size() == 1);
  CHECK(std::hypot(found[0].center_px.x - 131.5, found[0].center_px.y - 131.5) < 0.05);
}

TEST_CASE("search_window: a whole part's blob pins the centre; a cut-short or merged blob keeps it wide") {
  const cv::Mat templ = texture(100, 100, 41);
  const MatchModel model = MatchModel::train(templ, cv::Mat(), ModelParams{});
  const cv::Size image(640, 480);
  // A whole part: its 100 px box turned 30 degrees spans ~137 px; its centre is the blob's.
  const cv::Rect whole(252, 172, 137, 137);
  const cv::Rect w = search_window(whole, model, image);
  const cv::Rect grown(whole.x - 27, whole.y - 27, whole.width + 54, whole.height + 54);
  CHECK(w.contains(cv::Point(320, 240)));
  CHECK((w & grown) == w);                 // never wider than the grown blob
  CHECK(w.width < grown.width / 2);        // and far narrower for a whole part
  // Every window centre keeps the template's box (half-diagonal 71 px + 12 px slack) over every
  // side of the blob.
  CHECK(w.x + w.width - 1 - whole.x <= 83);
  CHECK(whole.x + whole.width - 1 - w.x <= 83);
  // Cut short: only the left 40 px of a part seen; its centre lies up to ~50 px right of the blob.
  const cv::Rect cut(300, 190, 40, 100);
  const cv::Rect wc = search_window(cut, model, image);
  CHECK(wc.contains(cv::Point(350, 240)));
  CHECK(wc.width > w.width);
  // Two touching parts in one blob (wider than any part): the grown blob, not an empty window.
  const cv::Rect merged(100, 200, 300, 100);
  const cv::Rect wm = search_window(merged, model, image);
  CHECK(wm.x == merged.x - 27);
  CHECK(wm.width == merged.width + 54);
  CHECK(wm.height < merged.height + 54);   // the other axis is still one part high
  // Clipped to the image.
  CHECK(search_window(cv::Rect(0, 0, 60, 60), model, image).x == 0);
}
