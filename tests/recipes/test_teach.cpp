// `cell teach` as an operator runs it: sample images on disk (simulated parts from `cell samples`,
// and drawn washers and nuts on a belt the simulator never makes), the taught recipe loaded by
// the recipe loader, and then judged on fresh parts by the line's own Inspector.
// CELL_TEACH_EVAL_PARTS=N judges N fresh parts per product (default 12; the acceptance run is 200).
#include <doctest/doctest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <numbers>
#include <random>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calibration/belt_frame.hpp"
#include "cell/line/inspector.hpp"
#include "cell/app/teach.hpp"
#include "recipe_fixture.hpp"
#include "recipes/load.hpp"
#include "support/command.hpp"

using cell_tests::CommandRun;
using cell_tests::run_cell;

namespace fs = std::filesystem;
using recipes_test::TempDir;

namespace {

int eval_parts() {
  const char* e = std::getenv("CELL_TEACH_EVAL_PARTS");
  return e != nullptr ? std::max(4, std::atoi(e)) : 12;
}

struct Table {
  int good = 0, bad = 0, escapes = 0, false_rejects = 0;
};

// Every image in dir/good and dir/bad judged by the line's Inspector with the recipe.
Table judge(const recipes::Recipe& r, const fs::path& dir) {
  calibration::BeltFrame frame;
  frame.px_per_mm = r.template_px_per_mm;
  cell::line::Inspector inspector(r, frame);
  Table t;
  for (const char* kind : {"good", "bad"}) {
    const bool is_good = std::string(kind) == "good";
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir / kind)) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    for (const auto& f : files) {
      const cv::Mat img = cv::imread(f.string(), cv::IMREAD_GRAYSCALE);
      const auto box = cell::app::find_part_box(img);
      const auto in = inspector.inspect(img, box.value_or(cv::Rect(0, 0, img.cols, img.rows)));
      (is_good ? t.good : t.bad)++;
      if (is_good && !in.verdict.accept) {
        ++t.false_rejects;
        MESSAGE("false reject " << f.filename().string() << ": " << std::string(cell::app::to_string(in.verdict.reason))
                                << " score " << in.score << " size " << in.size_along_mm << " x " << in.size_across_mm
                                << " defects " << in.defects.size() << " first at " << (in.defects.empty() ? cv::Rect() : in.defects[0].box_px)
                                << " part at " << in.center_px);
      }
      if (!is_good && in.verdict.accept) {
        ++t.escapes;
        MESSAGE("escape " << f.filename().string() << " score " << in.score);
      }
    }
  }
  return t;
}

// Teaches from 8 good + 4 bad samples of seed `teach_seed`, judges fresh sample images (seed 2),
// and, when `on_the_line`, runs the simulated line with the taught recipe (exit 0: 0 escapes,
// 0 false rejects, 0 never judged).
void teach_and_judge(const std::string& product, const std::string& name, int number, int teach_seed = 1,
                     bool on_the_line = false) {
  TempDir tmp;
  const std::string teach_dir = (tmp.path() / "teach").string();
  const std::string eval_dir = (tmp.path() / "eval").string();
  REQUIRE(run_cell("samples --product " + product + " --good 8 --bad 4 --seed " + std::to_string(teach_seed) +
              " --out " + teach_dir).status == 0);
  const int n = eval_parts();
  const int bad = n / 4;
  REQUIRE(run_cell("samples --product " + product + " --good " + std::to_string(n - bad) + " --bad " +
              std::to_string(bad) + " --seed 2 --out " + eval_dir).status == 0);
  const CommandRun t = run_cell("teach --good " + teach_dir + "/good --bad " + teach_dir + "/bad --name " + name +
                    " --number " + std::to_string(number) + " --library " + (tmp.path() / "lib").string());
  CAPTURE(t.out);
  REQUIRE(t.status == 0);
  CHECK(t.out.find("margin") != std::string::npos);
  const auto r = recipes::load_recipe(tmp.path() / "lib" / name);
  REQUIRE_MESSAGE(r.has_value(), r.error().message());
  CHECK(r->number == number);
  CHECK(fs::exists(tmp.path() / "lib" / name / "README.md"));
  CHECK(recipes_test::read_text(tmp.path() / "lib" / name / "README.md").find("cell teach --good") != std::string::npos);
  const Table tab = judge(r.value(), eval_dir);
  std::cout << product << " taught from 8 good + 4 bad, judged on " << tab.good << " good + " << tab.bad
            << " bad fresh parts: " << tab.escapes << " escapes, " << tab.false_rejects << " false rejects\n";
  CHECK(tab.escapes == 0);
  CHECK(tab.false_rejects == 0);
  if (on_the_line) {
    const CommandRun line = run_cell("run --product " + product + " --parts " + std::to_string(n) + " --" + product +
                         "-recipe " + name + " --recipes " + (tmp.path() / "lib").string());
    CAPTURE(line.out);
    CHECK(line.status == 0);
  }
}

// A flat washer (or a hex nut) lying on a light woven belt under uneven light: drawn here, not by
// the simulator. Defects: a chipped rim, a radial crack, a missing chunk.
cv::Mat drawn_part(bool nut, int defect, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const int w = 400, h = 300, k = 4;
  cv::Mat img(h * k, w * k, CV_8UC1);
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x)  // woven belt: light, with a diagonal weave
      img.at<unsigned char>(y, x) = static_cast<unsigned char>(165 + 10 * std::sin((x + y) * 0.05) * std::sin((x - y) * 0.05));
  const cv::Point c(static_cast<int>((w / 2 + (u(rng) - 0.5) * 60) * k), static_cast<int>((h / 2 + (u(rng) - 0.5) * 40) * k));
  const double angle = u(rng) * 360.0;
  const int r_out = 34 * k, r_in = 14 * k;
  if (nut) {
    std::vector<cv::Point> hex;
    for (int i = 0; i < 6; ++i) {
      const double a = (angle + 60.0 * i) * std::numbers::pi / 180.0;
      hex.emplace_back(c.x + static_cast<int>(r_out * std::cos(a)), c.y + static_cast<int>(r_out * std::sin(a)));
    }
    cv::fillConvexPoly(img, hex, cv::Scalar(70), cv::LINE_AA);
  } else {
    cv::circle(img, c, r_out, cv::Scalar(70), cv::FILLED, cv::LINE_AA);
  }
  cv::circle(img, c, r_out * 3 / 4, cv::Scalar(95), 3 * k, cv::LINE_AA);  // a chamfer ring
  cv::circle(img, c, r_in, cv::Scalar(168), cv::FILLED, cv::LINE_AA);     // the bore: belt shows
  const double a = angle * std::numbers::pi / 180.0;
  const cv::Point dir(static_cast<int>(std::cos(a) * 1000), static_cast<int>(std::sin(a) * 1000));
  if (defect == 1)  // chipped rim
    cv::circle(img, c + dir * r_out / 1000, 7 * k, cv::Scalar(168), cv::FILLED, cv::LINE_AA);
  if (defect == 2)  // radial crack
    cv::line(img, c + dir * (r_in + 3 * k) / 1000, c + dir * (r_out - 4 * k) / 1000, cv::Scalar(20), 2 * k, cv::LINE_AA);
  if (defect == 3)  // a bright scratch across the face
    cv::line(img, c + cv::Point(-20 * k, 18 * k), c + cv::Point(5 * k, 26 * k), cv::Scalar(200), 2 * k, cv::LINE_AA);
  cv::Mat small;
  cv::resize(img, small, {w, h}, 0, 0, cv::INTER_AREA);
  cv::Mat light(small.size(), CV_32F), f;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) light.at<float>(y, x) = static_cast<float>(0.85 + 0.3 * x / w);
  small.convertTo(f, CV_32F);
  f = f.mul(light) * (0.9 + 0.2 * u(rng));
  cv::Mat noise(f.size(), CV_32F);
  cv::randn(noise, 0, 2.5);
  f += noise;
  f.convertTo(small, CV_8U);
  return small;
}

void write_drawn(const fs::path& dir, bool nut, int good, int bad, unsigned seed) {
  std::mt19937 rng(seed);
  fs::create_directories(dir / "good");
  fs::create_directories(dir / "bad");
  for (int i = 0; i < good; ++i)
    REQUIRE(cv::imwrite((dir / "good" / ("g" + std::to_string(i) + ".png")).string(), drawn_part(nut, 0, rng)));
  for (int i = 0; i < bad; ++i)
    REQUIRE(cv::imwrite((dir / "bad" / ("b" + std::to_string(i) + ".png")).string(), drawn_part(nut, 1 + i % 3, rng)));
}

}  // namespace

TEST_CASE("teach_from_simulated_gears_separates_fresh_parts") { teach_and_judge("gear", "gear20", 2); }

// 12 fresh parts in the suite (about 8 s); CELL_TEACH_EVAL_PARTS=200 is the acceptance run.
// Seed 4's eight goods all measure the can's full length, while on the line a can's shaded lids
// sometimes fall below the size threshold (2 mm shorter): a tolerance taken from the samples'
// spread alone false-rejected 2 cans in 100; teach now measures how the size moves with the
// threshold.
TEST_CASE("teach_from_simulated_cans_separates_fresh_parts") { teach_and_judge("can", "can330", 1, 4, true); }

void teach_and_judge_drawn(bool nut) {
  {
    CAPTURE(nut);
    TempDir tmp;
    write_drawn(tmp.path() / "teach", nut, 8, 4, 5);
    write_drawn(tmp.path() / "eval", nut, 12, 6, 6);
    const std::string name = nut ? "nut" : "washer";
    const CommandRun t = run_cell("teach --good " + (tmp.path() / "teach" / "good").string() + " --bad " +
                      (tmp.path() / "teach" / "bad").string() + " --name " + name + " --number 7 --library " +
                      (tmp.path() / "lib").string() + " --px-per-mm 2");
    CAPTURE(t.out);
    REQUIRE(t.status == 0);
    if (nut) CHECK(t.out.find("6-fold symmetric, aligned over one period") != std::string::npos);
    const auto r = recipes::load_recipe(tmp.path() / "lib" / name);
    REQUIRE_MESSAGE(r.has_value(), r.error().message());
    const Table tab = judge(r.value(), tmp.path() / "eval");
    std::cout << name << " (drawn, woven belt) judged on " << tab.good << " good + " << tab.bad << " bad: "
              << tab.escapes << " escapes, " << tab.false_rejects << " false rejects\n";
    CHECK(tab.escapes == 0);
    CHECK(tab.false_rejects == 0);
  }
}

TEST_CASE("teach_works_on_a_washer_the_simulator_never_draws") { teach_and_judge_drawn(false); }

// Six-fold symmetric: aligned over a full turn its samples settle on mixed phases; teach finds the
// symmetry and aligns them over one period.
TEST_CASE("teach_works_on_a_nut_the_simulator_never_draws") { teach_and_judge_drawn(true); }

TEST_CASE("teach_refuses_a_recipe_that_cannot_separate_good_from_bad") {
  TempDir tmp;
  write_drawn(tmp.path() / "s", false, 8, 0, 5);
  // "Bad" samples that are good parts: no recipe can reject them and accept the good ones.
  write_drawn(tmp.path() / "b", false, 3, 0, 9);
  const CommandRun t = run_cell("teach --good " + (tmp.path() / "s" / "good").string() + " --bad " +
                    (tmp.path() / "b" / "good").string() + " --name w --number 3 --library " +
                    (tmp.path() / "lib").string() + " --px-per-mm 2");
  CAPTURE(t.out);
  CHECK(t.status == 1);
  CHECK(t.out.find("cannot separate") != std::string::npos);
  CHECK(t.out.find("(bad) accepted") != std::string::npos);
  CHECK_FALSE(fs::exists(tmp.path() / "lib" / "w"));
}
