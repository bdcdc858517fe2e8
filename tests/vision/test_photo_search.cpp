// Search on photographs the project did not make (Debian's opencv-doc example images, installed by
// scripts/setup.sh): templates cut from a photograph are found blind over +-180 deg in the whole
// photograph turned and shifted by known amounts.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cell/vision/match.hpp"
#include "reference_search.hpp"

using namespace cell::vision;

namespace {

const char* kDataDir = "/usr/share/doc/opencv-doc/examples/data/";

cv::Mat photo(const std::string& name) {
  const std::string path = std::string(kDataDir) + name;
  cv::Mat img = cv::imread(path, cv::IMREAD_GRAYSCALE);
  INFO("the opencv-doc package (scripts/setup.sh) provides " << path);
  REQUIRE(!img.empty());
  return img;
}

}  // namespace

TEST_CASE("templates 48..160 px cut from photographs are found blind in the turned, shifted photograph") {
  std::mt19937 rng(7);
  int trials = 0, misses = 0, look_alikes = 0;
  double worst_px = 0, worst_deg = 0;
  for (const char* name : {"fruits.jpg", "baboon.jpg", "building.jpg", "lena.jpg", "home.jpg", "pic3.png"}) {
    if (!std::filesystem::exists(std::string(kDataDir) + name)) continue;
    const cv::Mat src = photo(name);
    cv::Mat img;
    cv::resize(src, img, cv::Size(), 480.0 / src.rows, 480.0 / src.rows, cv::INTER_AREA);
    for (int size : {48, 64, 96, 128, 160}) {
      std::uniform_real_distribution<double> ux(size, img.cols - size), uy(size, img.rows - size), ua(-180, 180), us(-20, 20);
      const cv::Point2d c(std::round(ux(rng)) + 0.5 * ((size + 1) % 2), std::round(uy(rng)) + 0.5 * ((size + 1) % 2));
      const cv::Rect crop(static_cast<int>(c.x - (size - 1) / 2.0), static_cast<int>(c.y - (size - 1) / 2.0), size, size);
      const cv::Mat templ = img(crop).clone();
      const double angle = ua(rng);
      const cv::Point2d shift(us(rng), us(rng));
      cv::Mat a = cv::getRotationMatrix2D(cv::Point2f(static_cast<float>(img.cols / 2.0), static_cast<float>(img.rows / 2.0)), angle, 1.0);
      a.at<double>(0, 2) += shift.x;
      a.at<double>(1, 2) += shift.y;
      cv::Mat scene;
      cv::warpAffine(img, scene, a, img.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
      const cv::Point2d truth(a.at<double>(0, 0) * c.x + a.at<double>(0, 1) * c.y + a.at<double>(0, 2),
                              a.at<double>(1, 0) * c.x + a.at<double>(1, 1) * c.y + a.at<double>(1, 2));
      const double half_diagonal = 0.5 * std::hypot(size, size) + 2;
      if (truth.x < half_diagonal || truth.y < half_diagonal || truth.x > img.cols - half_diagonal ||
          truth.y > img.rows - half_diagonal)
        continue;  // the template turned would leave the scene
      // The reference's pose near the truth (the turned photograph is blurred by the resampling).
      const reference::Points pts = reference::points_of(templ, cv::Mat());
      double ref_score = 0;
      const reference::Pose ref = reference::best_near(scene, pts, {truth.x, truth.y, angle, 1}, 1, 1, 0.5, false, ref_score);
      const MatchModel model = MatchModel::train(templ, cv::Mat(), ModelParams{});
      Searcher searcher;
      SearchParams sp;
      sp.min_score = 0.7;
      sp.max_matches = 4;
      const auto found = searcher.find(model, scene, sp);
      const std::string photo_name = name; CAPTURE(photo_name); CAPTURE(size); CAPTURE(truth); CAPTURE(angle); CAPTURE(model.description());
      ++trials;
      CAPTURE(ref_score);
      if (ref_score < sp.min_score) continue;  // not a match the reference finds either
      int at = -1;
      for (std::size_t i = 0; i < found.size() && at < 0; ++i)
        if (std::hypot(found[i].center_px.x - ref.x, found[i].center_px.y - ref.y) < 0.1 &&
            reference::angle_diff(found[i].angle_deg, ref.angle_deg) < 0.1)
          at = static_cast<int>(i);
      const bool hit = at >= 0;
      const Match best = found.empty() ? Match{} : found[0];
      CAPTURE(at); CAPTURE(found.size());
      CAPTURE(best.center_px); CAPTURE(best.angle_deg); CAPTURE(best.score); CAPTURE(ref.x); CAPTURE(ref.y); CAPTURE(ref.angle_deg);
      CHECK(hit);
      misses += !hit;
      if (hit) {
        const Match& m = found[static_cast<std::size_t>(at)];
        worst_px = std::max(worst_px, std::hypot(m.center_px.x - ref.x, m.center_px.y - ref.y));
        worst_deg = std::max(worst_deg, reference::angle_diff(m.angle_deg, ref.angle_deg));
        // A match ranked above the cut one is a true look-alike (pic3.png repeats its shapes): the
        // reference scores it, at the pose the search gives, about as well as the cut place.
        for (int i = 0; i < at; ++i) {
          const Match& o = found[static_cast<std::size_t>(i)];
          const double other = reference::ncc(scene, pts, {o.center_px.x, o.center_px.y, o.angle_deg, 1});
          CAPTURE(o.center_px); CAPTURE(o.angle_deg); CAPTURE(other);
          CHECK(other > ref_score - 0.05);
          look_alikes += 1;
        }
      }
    }
  }
  MESSAGE("photo templates: " << trials << " trials, " << misses << " misses, " << look_alikes
          << " true look-alikes ranked above the cut place, worst " << worst_px << " px, " << worst_deg << " deg");
  CHECK(trials >= 20);
}
