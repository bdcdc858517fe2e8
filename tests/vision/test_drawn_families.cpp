// Product families the simulator does not draw, drawn here (drawn_parts.hpp places them): a stamped
// L-bracket with three holes and a printed label (the hex nuts and washers of
// test_vision_drawn_teach are others). It is taught by
// the teach code path `cell teach` runs from a few good and bad crops, then judged by the line's Inspector in whole
// 640x480 frames under light the samples did not have (gain 0.85..1.15, vignetting), about a quarter
// of the parts carrying a 2-3 mm defect of one of four kinds. 0 escapes, 0 false rejects, and the
// found pose against the drawn one.
// The suite judges 40 parts per method; CELL_DRAWN_PARTS=N judges N (the 200).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdlib>
#include <numbers>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "cell/app/teach.hpp"
#include "cell/line/inspector.hpp"
#include "drawn_parts.hpp"

using namespace cell;

namespace {

constexpr double kPxPerMm = 4.0;
constexpr double k = kPxPerMm;  // mm -> px inside the shading functions

bool inside(double x, double y, double x0, double y0, double x1, double y1) {
  return x >= x0 * k && x < x1 * k && y >= y0 * k && y < y1 * k;
}

// A stamped L-bracket, 30 x 24 mm: a 9 mm wide bottom bar and left bar, three 4 mm holes, a faint
// rolled grain. Defects: 0 a hole punched 2.5 mm off place, 1 a 2.5 mm corner chipped off, 2 a 2.5 mm blob of
// weld spatter, 3 a 3 mm scratch, 4 a hole not punched (metal where the belt shows), 5 a hole half
// covered (a burr or a slug left in it).
drawn::Part bracket(int defect = -1) {
  return {[=](double x, double y) {
            const double metal = 175 + 0.3 * x - 0.15 * y + 8 * std::sin(0.35 * (x + 2 * y));
            const bool plate = inside(x, y, -15, 3, 15, 12) || inside(x, y, -15, -12, -6, 12);
            if (!plate) return drawn::kBelt;
            if (defect == 1 && x < -12.5 * k && y < -9.5 * k) return drawn::kBelt;
            if (defect == 2 && std::hypot(x, y - 7.5 * k) < 1.25 * k) return 245.0;  // weld spatter
            if (defect == 3 && std::abs(y + 3 * k - 0.3 * (x + 10.5 * k)) < 0.35 * k && x > -13 * k && x < -10 * k) return 90.0;
            // A hole punched 2.5 mm off its place, one not punched, one half covered.
            const bool hole1 = defect != 4 && std::hypot(x - (defect == 0 ? 6.5 : 9) * k, y - 7.5 * k) < 2 * k;
            const bool hole2 = std::hypot(x + 10.5 * k, y + 7 * k) < 2 * k && !(defect == 5 && x > -10.5 * k);
            const bool hole3 = std::hypot(x + 10.5 * k, y - 7.5 * k) < 2 * k;
            if (hole1 || hole2 || hole3) return drawn::kBelt;
            return metal;
          },
          std::hypot(15.0, 12.0) * k + 1};
}

// A printed label, 30 x 20 mm: light paper carrying dark print (drawn::label; the print is as dark
// as the belt or darker, so it must not be taken for a hole). Defects: 0 a 2.5 mm smudge of ink on
// the paper, 1 a 2.5 mm corner torn off, 2 a 3 mm scratch through the print and the paper, 3 a
// 2.5 mm patch of print missing (paper where ink should be).
drawn::Part printed_label(int defect = -1) {
  const drawn::Part l = drawn::label(30 * k, 20 * k, 5);
  return {[=](double x, double y) {
            const double v = l.shade(x, y);
            if (std::isnan(v)) return v;
            if (defect == 0 && std::hypot(x - 6 * k, y - 5 * k) < 1.25 * k) return 40.0;
            if (defect == 1 && x > 12.5 * k && y > 7.5 * k) return drawn::kBelt;
            if (defect == 2 && std::abs(y - 0.4 * x) < 0.35 * k && x > -10 * k && x < -7 * k) return 250.0;
            if (defect == 3 && v < 150 && std::abs(x + 2 * k) < 1.25 * k && std::abs(y) < 10 * k) return 225.0;
            return v;
          },
          l.radius_px};
}

struct Family {
  const char* name;
  drawn::Part (*draw)(int defect);
  int number;
  int kinds;  // of defect, 0..kinds-1
  int holes;  // through-holes teach must find (a label's dark print is none)
};

int judged_parts() {
  const char* v = std::getenv("CELL_DRAWN_PARTS");
  return v ? std::max(8, std::atoi(v)) : 40;
}

// The pose found against the drawn one: the recipe's point is the taught silhouette's centroid and
// its angle 0 the first good sample's, so the found pose is the drawn one composed with a fixed
// offset (point p0 in part coordinates, turn a0). The offset is fitted over the judged parts; what
// is left is each part's pose error.
struct PoseErrors {
  std::vector<drawn::Pose> truth, found;
  double max_px = 0, max_deg = 0;
  void fit() {
    std::complex<double> turn = 0;
    for (std::size_t i = 0; i < truth.size(); ++i) turn += std::polar(1.0, (found[i].angle_deg - truth[i].angle_deg) * std::numbers::pi / 180);
    const double a0 = std::arg(turn) * 180 / std::numbers::pi;
    // The image turns a part counter-clockwise by its angle (y down): part (x, y) -> (c x + s y, -s x + c y).
    auto to_part = [](double dx, double dy, double deg) {
      const double a = deg * std::numbers::pi / 180, c = std::cos(a), s = std::sin(a);
      return std::complex<double>(c * dx - s * dy, s * dx + c * dy);
    };
    std::complex<double> p0 = 0;
    for (std::size_t i = 0; i < truth.size(); ++i) p0 += to_part(found[i].x - truth[i].x, found[i].y - truth[i].y, truth[i].angle_deg);
    p0 /= static_cast<double>(truth.size());
    for (std::size_t i = 0; i < truth.size(); ++i) {
      const std::complex<double> p = to_part(found[i].x - truth[i].x, found[i].y - truth[i].y, truth[i].angle_deg);
      max_px = std::max(max_px, std::abs(p - p0));
      double d = std::remainder(found[i].angle_deg - truth[i].angle_deg - a0, 360.0);
      max_deg = std::max(max_deg, std::abs(d));
    }
  }
};

cv::Mat shot(const drawn::Part& part, cv::Size size, drawn::Pose pose, int seed, double gain = 1.0, double vignetting = 0.0) {
  cv::Mat img = drawn::belt(size, seed);
  drawn::place(img, part, pose);
  drawn::light(img, gain, 0.0, vignetting, 1.5, seed);
  return img;
}

// The family taught from 8 good and 4 bad 280x280 crops, as `cell teach` does; rng goes on to
// place the judged parts.
app::TeachResult teach(const Family& f, recipes::MatchMethod method, std::mt19937& rng) {
  std::uniform_real_distribution<double> jitter(-6, 6), turn(-180, 180);
  std::vector<app::TeachSample> good, bad;
  // The first good, whose crop becomes the template, lies square to the camera as a user lays the
  // reference part (a part turned 45 deg would make the template half belt); the others any way.
  for (int i = 0; i < 8; ++i)
    good.push_back({"good" + std::to_string(i),
                    shot(f.draw(-1), {280, 280}, {139.5 + jitter(rng), 139.5 + jitter(rng), i == 0 ? 0.5 * jitter(rng) : turn(rng)}, 100 + i)});
  for (int i = 0; i < 4; ++i)
    bad.push_back({"bad" + std::to_string(i), shot(f.draw(i), {280, 280}, {139.5 + jitter(rng), 139.5 + jitter(rng), turn(rng)}, 200 + i)});
  app::TeachOptions o;
  o.name = f.name;
  o.number = f.number;
  o.px_per_mm = kPxPerMm;
  o.method = method;
  return app::teach_recipe(good, bad, o);
}

void teach_and_judge(const Family& f, recipes::MatchMethod method, int parts) {
  const std::string method_name = recipes::to_string(method);
  const std::string family = f.name;
  CAPTURE(family);
  CAPTURE(method_name);
  std::mt19937 rng(static_cast<unsigned>(f.number));
  std::uniform_real_distribution<double> turn(-180, 180);
  const app::TeachResult taught = teach(f, method, rng);
  INFO(taught.summary);
  INFO(taught.error);
  REQUIRE(taught.recipe);
  CHECK(taught.summary.find("no rotational symmetry") != std::string::npos);
  const std::string holes = f.holes == 0 ? "through-hole" : std::to_string(f.holes) + " through-hole";
  CHECK((taught.summary.find(holes) != std::string::npos) == (f.holes > 0));
  calibration::BeltFrame frame;
  frame.px_per_mm = kPxPerMm;
  line::Inspector inspector(*taught.recipe, frame);
  // Where the template, turned any way, lies wholly in the frame (the borders have their own test
  // case below).
  const double reach = std::hypot(taught.recipe->template_image.cols, taught.recipe->template_image.rows) / 2 + 1;
  REQUIRE(reach < 230);
  std::uniform_real_distribution<double> ux(reach, 639 - reach), uy(reach, 479 - reach), ugain(0.85, 1.15);
  int false_rejects = 0, escapes = 0, goods = 0, bads = 0;
  std::vector<int> missed_kind(static_cast<std::size_t>(f.kinds), 0);
  PoseErrors pose;
  for (int i = 0; i < parts; ++i) {
    const int defect = i % 4 == 0 ? (i / 4) % f.kinds : -1;  // a quarter defective, the kinds in turn
    const drawn::Pose truth{ux(rng), uy(rng), turn(rng)};
    const cv::Mat img = shot(f.draw(defect), {640, 480}, truth, 1000 + i, ugain(rng), 0.1);
    const auto all = inspector.inspect_all(img, 1);
    CAPTURE(i); CAPTURE(defect); CAPTURE(truth.x); CAPTURE(truth.y); CAPTURE(truth.angle_deg);
    // Found at the part: the recipe's point lies within a few mm of the drawn centre.
    const bool at_part = !all.empty() && std::hypot(all.front().center_px.x - truth.x, all.front().center_px.y - truth.y) < 6 * k;
    const bool accepted = at_part && all.front().verdict.accept;
    if (!all.empty()) {
      const std::string reason = line::to_string(all.front().verdict.reason);
      CAPTURE(all.front().score); CAPTURE(reason); CAPTURE(all.front().center_px.x); CAPTURE(all.front().center_px.y);
      CHECK(accepted == (defect < 0));
      // A hole not punched or half covered is rejected for that, with its own reason.
      if (defect >= 4 && at_part) CHECK(all.front().verdict.reason == line::Reason::missing_hole);
    } else {
      CHECK(defect >= 0);
    }
    if (at_part && defect < 0) {
      pose.truth.push_back(truth);
      pose.found.push_back({all.front().center_px.x, all.front().center_px.y, all.front().angle_deg});
    }
    (defect < 0 ? goods : bads)++;
    false_rejects += defect < 0 && !accepted;
    escapes += defect >= 0 && accepted;
    if (defect >= 0 && accepted) ++missed_kind[static_cast<std::size_t>(defect)];
  }
  REQUIRE(pose.truth.size() >= 2);
  pose.fit();
  std::string by_kind;
  for (int m : missed_kind) by_kind += (by_kind.empty() ? "" : "/") + std::to_string(m);
  MESSAGE(family << " " << method_name << ": " << goods << " good, " << false_rejects << " rejected; " << bads << " defective, " << escapes
                 << " accepted (by kind " << by_kind << "); min_score " << taught.recipe->min_score << "; found vs drawn over " << pose.truth.size() << " good parts: max "
                 << pose.max_px << " px, " << pose.max_deg << " deg");
  CHECK(false_rejects == 0);
  CHECK(escapes == 0);
  CHECK(pose.max_px < 0.5);
  CHECK(pose.max_deg < 0.3);
}

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
// Under a sanitizer, NCC only (as test_vision_drawn_teach): the methods differ only in the score,
// whose kernels test_vision_scores checks under the sanitizers.
constexpr recipes::MatchMethod kMethods[] = {recipes::MatchMethod::ncc};
#else
constexpr recipes::MatchMethod kMethods[] = {recipes::MatchMethod::ncc, recipes::MatchMethod::l1, recipes::MatchMethod::l2};
#endif

}  // namespace

TEST_CASE("stamped L-brackets taught from crops are judged right in whole frames under changed light") {
  for (recipes::MatchMethod m : kMethods) teach_and_judge({"bracket", bracket, 21, 6, 3}, m, judged_parts());
}

TEST_CASE("printed labels taught from crops are judged right in whole frames under changed light") {
  // The suite teaches the label with NCC only (each teach of its 150 px template costs seconds);
  // CELL_DRAWN_PARTS=N runs every method.
  for (recipes::MatchMethod m : kMethods)
    if (m == recipes::MatchMethod::ncc || std::getenv("CELL_DRAWN_PARTS")) teach_and_judge({"label", printed_label, 22, 4, 0}, m, judged_parts());
}

namespace {

// The template -> image map of a pose as the search reports it: template px t goes to
// centre + M(angle) (t - template centre), M = [[c, s], [-s, c]] (counter-clockwise, y down).
cv::Point2d turned(cv::Point2d v, double deg) {
  const double a = deg * std::numbers::pi / 180, c = std::cos(a), s = std::sin(a);
  return {c * v.x + s * v.y, -s * v.x + c * v.y};
}

struct TemplatePose {
  cv::Point2d centre;  // the template's centre in the image
  double angle_deg = 0;
};

// The template's pose the search reports for an inspection: its centre is the recipe's origin
// turned back out of the reported point.
TemplatePose template_pose(const recipes::Recipe& r, const line::Inspection& in) {
  return {in.center_px - turned({r.origin_x_px, r.origin_y_px}, in.angle_deg), in.angle_deg};
}

// Zero-mean NCC of the template's care pixels turned by exactly 180 deg with its centre at c (a
// direct loop: image pixel c - (t - template centre) against template pixel t). -2 where a care
// pixel falls outside the image.
double ncc_turned_180(const cv::Mat& img, const cv::Mat& templ, const cv::Mat& mask, cv::Point2d c) {
  const double tcx = (templ.cols - 1) / 2.0, tcy = (templ.rows - 1) / 2.0;
  double n = 0, st = 0, si = 0, stt = 0, sii = 0, sti = 0;
  for (int y = 0; y < templ.rows; ++y)
    for (int x = 0; x < templ.cols; ++x) {
      if (!mask.at<std::uint8_t>(y, x)) continue;
      const int ix = static_cast<int>(std::lround(c.x + tcx - x)), iy = static_cast<int>(std::lround(c.y + tcy - y));
      if (ix < 0 || iy < 0 || ix >= img.cols || iy >= img.rows) return -2;
      const double t = templ.at<std::uint8_t>(y, x), i = img.at<std::uint8_t>(iy, ix);
      n += 1, st += t, si += i, stt += t * t, sii += i * i, sti += t * i;
    }
  const double vt = stt - st * st / n, vi = sii - si * si / n;
  return vt > 0 && vi > 0 ? (sti - st * si / n) / std::sqrt(vt * vi) : 0.0;
}

}  // namespace

TEST_CASE("a taught bracket is found and judged right at each border of the frame, its template box cut by the edge") {
  // The template is as big as the part turned any way (158 x 156 px for the 120 x 96 px bracket):
  // at a border, the box reaches out of the frame while every care pixel is still in it.
  const Family f{"bracket", bracket, 21, 6, 3};
  std::mt19937 rng(static_cast<unsigned>(f.number));
  const app::TeachResult taught = teach(f, recipes::MatchMethod::ncc, rng);
  INFO(taught.summary);
  REQUIRE(taught.recipe);
  const recipes::Recipe& r = *taught.recipe;
  cv::Mat care(r.template_image.size(), CV_8UC1, cv::Scalar(255));
  if (!r.template_mask.empty()) care = r.template_mask != 0;
  calibration::BeltFrame frame;
  frame.px_per_mm = kPxPerMm;
  line::Inspector inspector(r, frame);
  const cv::Size size(640, 480);

  // The template's pose relative to the drawn part's (fixed by teach), from a part in the middle.
  const drawn::Pose mid{320.3, 240.6, 17.0};
  const auto at_mid = inspector.inspect_all(shot(f.draw(-1), size, mid, 500), 1);
  REQUIRE(at_mid.size() == 1);
  REQUIRE(at_mid.front().verdict.accept);
  const TemplatePose p0 = template_pose(r, at_mid.front());
  const cv::Point2d offset = turned(p0.centre - cv::Point2d(mid.x, mid.y), -mid.angle_deg);  // in the part's frame
  const double a0 = p0.angle_deg - mid.angle_deg;

  // Care pixels and box corners of the template, from its centre, turned to a template angle.
  const cv::Point2d tc((r.template_image.cols - 1) / 2.0, (r.template_image.rows - 1) / 2.0);
  std::vector<cv::Point2d> care_px;
  for (int y = 0; y < care.rows; ++y)
    for (int x = 0; x < care.cols; ++x)
      if (care.at<std::uint8_t>(y, x)) care_px.emplace_back(x - tc.x, y - tc.y);
  const std::vector<cv::Point2d> corners{{-tc.x - 0.5, -tc.y - 0.5}, {tc.x + 0.5, -tc.y - 0.5}, {-tc.x - 0.5, tc.y + 0.5}, {tc.x + 0.5, tc.y + 0.5}};
  auto extent = [](const std::vector<cv::Point2d>& pts, double deg) {
    cv::Rect2d e(1e9, 1e9, -2e9, -2e9);
    double x1 = -1e9, y1 = -1e9;
    for (const cv::Point2d& p : pts) {
      const cv::Point2d q = turned(p, deg);
      e.x = std::min(e.x, q.x), e.y = std::min(e.y, q.y), x1 = std::max(x1, q.x), y1 = std::max(y1, q.y);
    }
    return cv::Rect2d(e.x, e.y, x1 - e.x, y1 - e.y);
  };

  // A drawn pose whose template lies at `template_deg` with its care pixels `gap_px` from `border`
  // (0 left, 1 top, 2 right, 3 bottom; a negative gap cuts them), along that border at `along`;
// border -1: in the middle of the frame.
  auto pose_at = [&](int border, double template_deg, double gap_px, double along) {
    const cv::Rect2d e = extent(care_px, template_deg);
    cv::Point2d c(320.3, 240.6);
    if (border == 0) c = {gap_px - e.x, along};
    if (border == 2) c = {size.width - 1 - gap_px - (e.x + e.width), along};
    if (border == 1) c = {along, gap_px - e.y};
    if (border == 3) c = {along, size.height - 1 - gap_px - (e.y + e.height)};
    const double part_deg = template_deg - a0;
    const cv::Point2d part = c - turned(offset, part_deg);
    return std::pair{drawn::Pose{part.x, part.y, part_deg}, TemplatePose{c, template_deg}};
  };
  auto plain_shot = [&](const drawn::Pose& truth) {
    cv::Mat img = drawn::belt(size, 0, 90, 0);
    drawn::place(img, f.draw(-1), truth);
    return img;
  };
  auto inside = [&](const cv::Rect2d& e, cv::Point2d c) {
    return c.x + e.x >= 0 && c.y + e.y >= 0 && c.x + e.x + e.width <= size.width - 1 && c.y + e.y + e.height <= size.height - 1;
  };

  int found = 0, cases = 0, referenced = 0;
  double worst_px = 0, worst_deg = 0, worst_ref = 0, worst_size_mm = 0;
  const double template_angles[] = {0.0, 27.0, 90.0, 141.0, 180.0, -63.0};
  for (int border = 0; border < 4; ++border)
    for (double deg : template_angles) {
      const double along = (border % 2 == 0 ? 200.0 : 290.0) + 0.37 * deg;
      const auto [truth, expect] = pose_at(border, deg, 2.0, along);
      const cv::Rect2d care_e = extent(care_px, deg), box_e = extent(corners, deg);
      CAPTURE(border); CAPTURE(deg); CAPTURE(expect.centre.x); CAPTURE(expect.centre.y);
      REQUIRE(inside(care_e, expect.centre));   // every care pixel in the frame ...
      REQUIRE(!inside(box_e, expect.centre));   // ... the template's box not
      const cv::Mat img = shot(f.draw(-1), size, truth, 600 + cases, 1.0, 0.1);
      const auto all = inspector.inspect_all(img, 1);
      ++cases;
      REQUIRE(all.size() == 1);
      const TemplatePose got = template_pose(r, all.front());
      const double dpx = std::hypot(got.centre.x - expect.centre.x, got.centre.y - expect.centre.y);
      const double ddeg = std::abs(std::remainder(got.angle_deg - expect.angle_deg, 360.0));
      const std::string reason = line::to_string(all.front().verdict.reason);
      CAPTURE(all.front().score); CAPTURE(reason); CAPTURE(dpx); CAPTURE(ddeg);
      CHECK(dpx < 1.0);
      CHECK(ddeg < 0.5);
      CHECK(all.front().verdict.accept);
      // Its size is the part's, not the part's plus what the frame's edge shows beyond it: on a
      // plain belt (where the size does not wobble with the belt's grain) the same as in the middle.
      {
        const cv::Mat plain_edge = plain_shot(truth), plain_mid = plain_shot(pose_at(-1, deg, 0, 0).first);
        const auto e = inspector.inspect_all(plain_edge, 1), m = inspector.inspect_all(plain_mid, 1);
        REQUIRE(e.size() == 1);
        REQUIRE(m.size() == 1);
        CAPTURE(e.front().size_along_mm); CAPTURE(e.front().size_across_mm);
        CAPTURE(m.front().size_along_mm); CAPTURE(m.front().size_across_mm);
        const double off = std::max(std::abs(e.front().size_along_mm - m.front().size_along_mm), std::abs(e.front().size_across_mm - m.front().size_across_mm));
        CHECK(off <= 0.5);
        worst_size_mm = std::max(worst_size_mm, off);
      }
      found += dpx < 1.0 && ddeg < 0.5 && all.front().verdict.accept;
      worst_px = std::max(worst_px, dpx), worst_deg = std::max(worst_deg, ddeg);
      // At exactly 180 deg (a pose every full-turn grid holds, sampled exactly) the search's score
      // is the best integer position's NCC: the direct loop over the same care pixels agrees.
      if (deg == 180.0) {
        double ref = -2;
        const cv::Point2d g(std::round(got.centre.x + tc.x) - tc.x, std::round(got.centre.y + tc.y) - tc.y);
        for (int dy = -3; dy <= 3; ++dy)
          for (int dx = -3; dx <= 3; ++dx) ref = std::max(ref, ncc_turned_180(img, r.template_image, care, g + cv::Point2d(dx, dy)));
        CAPTURE(ref);
        CHECK(std::abs(ref - all.front().score) < 1e-3);
        worst_ref = std::max(worst_ref, std::abs(ref - all.front().score));
        ++referenced;
      }
    }
  MESSAGE("bracket at the borders: " << found << " of " << cases << " found within 1 px / 0.5 deg and accepted (worst " << worst_px << " px, "
                                     << worst_deg << " deg, size " << worst_size_mm << " mm off the middle's); score vs direct NCC at 180 deg over " << referenced << ": worst " << worst_ref);

  // Cut by the border: 12 px of its care pixels out of the frame. Never judged good.
  for (int border = 0; border < 4; ++border)
    for (double deg : {0.0, 90.0, 141.0}) {
      const auto [truth, expect] = pose_at(border, deg, -12.0, border % 2 == 0 ? 240.0 : 320.0);
      const cv::Mat img = shot(f.draw(-1), size, truth, 700 + border, 1.0, 0.1);
      const auto all = inspector.inspect_all(img, 1);
      CAPTURE(border); CAPTURE(deg);
      const bool accepted = !all.empty() && all.front().verdict.accept;
      if (!all.empty()) {
        const TemplatePose got = template_pose(r, all.front());
        MESSAGE("cut at border " << border << ", " << deg << " deg: found at score " << all.front().score << ", "
                                 << std::hypot(got.centre.x - expect.centre.x, got.centre.y - expect.centre.y) << " px from the part, "
                                 << std::string(line::to_string(all.front().verdict.reason)));
      } else {
        MESSAGE("cut at border " << border << ", " << deg << " deg: not found");
      }
      CHECK(!accepted);
    }
}
