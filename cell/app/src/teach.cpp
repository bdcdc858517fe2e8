#include "cell/app/teach.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <system_error>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calibration/belt_frame.hpp"
#include "cell/line/inspector.hpp"
#include "cell/vision/match.hpp"
#include "cell/vision/verify.hpp"
#include "recipes/load.hpp"
#include "recipes/schema.hpp"

namespace cell::app {

// The line, as the commands and the composition root speak of it.
using namespace cell::line;
namespace {

namespace fs = std::filesystem;

// The part in one sample: its mask in image coordinates and bounding box.
struct Segment {
  cv::Mat mask;  // CV_8UC1 image-sized, 255 = part
  cv::Rect box;
  cv::Point2d centroid;
};

// Part vs belt: the belt's gray level and spread are measured on the image border (robustly:
// median and MAD), and the part is every pixel that differs from the belt by more than the belt's
// own variation, bright or dark. The part is the largest such component. Small holes in it are
// filled; large ones stay don't-care only when they show the belt (a washer's bore): a dark print
// on the part (a label's logo) also differs little from the belt's level, but it is not the belt.
// Whether an enclosed region shows the belt (a through-hole) rather than dark print on the part:
// away from its rim (blurred with the part), its level is the belt plane's within the belt's own
// variation, and on a textured belt it is textured like the belt (print is flat ink).
bool shows_belt(const cv::Mat& blur, const cv::Mat& plane, const cv::Mat& region, double sigma, double belt_spread) {
  cv::Mat core;
  cv::erode(region, core, cv::getStructuringElement(cv::MORPH_ELLIPSE, {5, 5}));
  std::vector<double> d;
  for (int y = 0; y < core.rows; ++y)
    for (int x = 0; x < core.cols; ++x)
      if (core.at<unsigned char>(y, x)) d.push_back(blur.at<unsigned char>(y, x) - plane.at<double>(y, x));
  if (d.size() < 8) return true;  // too thin to tell: left as it was segmented
  std::nth_element(d.begin(), d.begin() + static_cast<long>(d.size() / 2), d.end());
  const double level = d[d.size() / 2];
  for (double& v : d) v = std::abs(v - level);
  std::nth_element(d.begin(), d.begin() + static_cast<long>(d.size() / 2), d.end());
  const double spread = 1.4826 * d[d.size() / 2];
  constexpr double kTexturedBelt = 3.0;  // gray levels of spread: below, a plain belt
  return std::abs(level) <= std::max(6.0, 3.0 * sigma) && (belt_spread < kTexturedBelt || spread >= 0.3 * belt_spread);
}

std::optional<Segment> segment_part(const cv::Mat& gray, const cv::Rect& roi) {
  const cv::Mat img = gray(roi);
  cv::Mat blur;
  cv::GaussianBlur(img, blur, {5, 5}, 1.2);
  // The belt: a plane a + b x + c y fitted to the border (uneven light), its spread robustly.
  std::vector<cv::Point> pts;
  for (int y = 0; y < blur.rows; ++y)
    for (int x = 0; x < blur.cols; ++x)
      if (x < 2 || y < 2 || x >= blur.cols - 2 || y >= blur.rows - 2) pts.emplace_back(x, y);
  cv::Mat A(static_cast<int>(pts.size()), 3, CV_64F), v(static_cast<int>(pts.size()), 1, CV_64F);
  for (int i = 0; i < A.rows; ++i) {
    const cv::Point p = pts[static_cast<std::size_t>(i)];
    A.at<double>(i, 0) = 1.0, A.at<double>(i, 1) = p.x, A.at<double>(i, 2) = p.y;
    v.at<double>(i, 0) = blur.at<unsigned char>(p);
  }
  cv::Mat coef;
  cv::solve(A, v, coef, cv::DECOMP_SVD);
  std::vector<double> dev;
  for (int i = 0; i < A.rows; ++i) dev.push_back(std::abs(v.at<double>(i, 0) - cv::Mat(A.row(i) * coef).at<double>(0, 0)));
  std::nth_element(dev.begin(), dev.begin() + static_cast<long>(dev.size() / 2), dev.end());
  const double belt_spread = 1.4826 * dev[dev.size() / 2];
  const double sigma = std::max(2.0, belt_spread);
  cv::Mat plane(blur.size(), CV_64F), blur64, diff64, diff;
  for (int y = 0; y < blur.rows; ++y)
    for (int x = 0; x < blur.cols; ++x)
      plane.at<double>(y, x) = coef.at<double>(0) + coef.at<double>(1) * x + coef.at<double>(2) * y;
  blur.convertTo(blur64, CV_64F);
  diff64 = cv::abs(blur64 - plane);
  diff64.convertTo(diff, CV_8U);
  const cv::Mat bin = diff > std::max(15.0, 5.0 * sigma);
  cv::morphologyEx(bin, bin, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_ELLIPSE, {3, 3}));
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(bin, labels, stats, centroids, 8, CV_32S);
  int best = -1, best_area = 0;
  for (int i = 1; i < n; ++i)
    if (stats.at<int>(i, cv::CC_STAT_AREA) > best_area) best_area = stats.at<int>(i, cv::CC_STAT_AREA), best = i;
  if (best < 0 || best_area < 64) return std::nullopt;
  cv::Mat part = labels == best;
  // Holes: background pixels enclosed by the part.
  cv::Mat filled = part.clone();
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(part.clone(), contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  cv::drawContours(filled, contours, -1, cv::Scalar(255), cv::FILLED);
  const cv::Mat holes = filled & ~part;
  cv::Mat hole_labels, hole_stats, hole_centroids;
  const int nh = cv::connectedComponentsWithStats(holes, hole_labels, hole_stats, hole_centroids, 8, CV_32S);
  for (int h = 1; h < nh; ++h)
    if (hole_stats.at<int>(h, cv::CC_STAT_AREA) * 33 < best_area || !shows_belt(blur, plane, hole_labels == h, sigma, belt_spread))
      part |= (hole_labels == h);
  // The care mask takes a ring of belt around the part: the outline's contrast is what locates
  // the part (a uniformly bright part alone correlates poorly), while the belt further out, which
  // changes from image to image, stays don't-care.
  cv::dilate(part, part, cv::getStructuringElement(cv::MORPH_ELLIPSE, {7, 7}));
  Segment s;
  s.mask = cv::Mat::zeros(gray.size(), CV_8UC1);
  part.copyTo(s.mask(roi));
  const cv::Rect b(stats.at<int>(best, cv::CC_STAT_LEFT), stats.at<int>(best, cv::CC_STAT_TOP),
                   stats.at<int>(best, cv::CC_STAT_WIDTH), stats.at<int>(best, cv::CC_STAT_HEIGHT));
  s.box = b + roi.tl();
  s.centroid = cv::Point2d(centroids.at<double>(best, 0), centroids.at<double>(best, 1)) +
               cv::Point2d(roi.tl());
  return s;
}

// The part's extent in a template, as the line measures it: the largest region (closed by 5 px)
// that differs from the border's median by more than `fraction` of the part's contrast, at
// least 8 gray levels.
cv::Size2d extent_px(const cv::Mat& templ, const cv::Mat& mask, double fraction) {
  cv::Mat border_mask(templ.size(), CV_8UC1, cv::Scalar(255));
  border_mask(cv::Rect(2, 2, templ.cols - 4, templ.rows - 4)).setTo(0);
  const cv::Mat inside = mask.empty() ? ~border_mask : (mask > 0) & ~border_mask;
  auto median_of = [&](const cv::Mat& where) {
    std::vector<unsigned char> v;
    for (int y = 0; y < templ.rows; ++y)
      for (int x = 0; x < templ.cols; ++x)
        if (where.at<unsigned char>(y, x)) v.push_back(templ.at<unsigned char>(y, x));
    if (v.empty()) return 0.0;
    std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
    return static_cast<double>(v[v.size() / 2]);
  };
  const double background = median_of(border_mask), part = median_of(inside);
  cv::Mat diff;
  cv::absdiff(templ, cv::Scalar(background), diff);
  cv::Mat fg = diff > std::max(8.0, fraction * std::abs(part - background));
  cv::morphologyEx(fg, fg, cv::MORPH_CLOSE, cv::getStructuringElement(cv::MORPH_RECT, {5, 5}));
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(fg, labels, stats, centroids, 8, CV_32S);
  int best = 0;
  for (int i = 1; i < n; ++i)
    if (best == 0 || stats.at<int>(i, cv::CC_STAT_AREA) > stats.at<int>(best, cv::CC_STAT_AREA)) best = i;
  if (best == 0) return {};
  return {static_cast<double>(stats.at<int>(best, cv::CC_STAT_WIDTH)), static_cast<double>(stats.at<int>(best, cv::CC_STAT_HEIGHT))};
}

// Resamples `image` into the template frame at the match's pose (as verify does).
cv::Mat to_template_frame(const cv::Mat& image, const vision::Match& m, cv::Size templ, int interp) {
  const cv::Point2f tc(static_cast<float>(templ.width - 1) / 2.0f, static_cast<float>(templ.height - 1) / 2.0f);
  cv::Mat M = cv::getRotationMatrix2D(tc, m.angle_deg, m.scale);
  M.at<double>(0, 2) += m.center_px.x - tc.x;
  M.at<double>(1, 2) += m.center_px.y - tc.y;
  cv::Mat out;
  cv::warpAffine(image, out, M, templ, interp | cv::WARP_INVERSE_MAP, cv::BORDER_REPLICATE);
  return out;
}

// Rotational symmetry. A part that looks like itself turned by 360/n degrees (a hex nut: n = 6,
// a 20-tooth gear: 20) has n equally good alignments in a full turn, and a search over the whole
// turn can settle on different ones for different samples, or on none precisely. Such a part is
// searched over one period only: every pose of it is one of those.
constexpr int kMaxSymmetryOrder = 36;  // a round part: searched over +-5 degrees, not a full turn

// Similarity (zero-mean correlation over the care pixels both share) of the template with itself
// turned by `angle_deg` about `centre`.
double turned_similarity(const cv::Mat& templ, const cv::Mat& mask, cv::Point2f centre, double angle_deg) {
  const cv::Mat M = cv::getRotationMatrix2D(centre, angle_deg, 1.0);
  cv::Mat turned, turned_mask, a, b;
  cv::warpAffine(templ, turned, M, templ.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  cv::warpAffine(mask, turned_mask, M, templ.size(), cv::INTER_NEAREST, cv::BORDER_CONSTANT, cv::Scalar(0));
  const cv::Mat both = (mask > 0) & (turned_mask > 0);
  if (cv::countNonZero(both) < 32) return 0.0;
  templ.convertTo(a, CV_64F);
  turned.convertTo(b, CV_64F);
  const double ma = cv::mean(a, both)[0], mb = cv::mean(b, both)[0];
  a -= ma, b -= mb;
  const cv::Mat care = both / 255;
  cv::Mat care64;
  care.convertTo(care64, CV_64F);
  const double ab = cv::sum(a.mul(b).mul(care64))[0], aa = cv::sum(a.mul(a).mul(care64))[0],
               bb = cv::sum(b.mul(b).mul(care64))[0];
  return aa > 0 && bb > 0 ? ab / std::sqrt(aa * bb) : 0.0;
}

// A part that looks like itself turned by any angle (a disc, a ring, a washer: every whole degree
// correlates at least this well) has no angle to find: it is searched without turning, and its
// angle is reported as 0.
constexpr double kFullSymmetryNcc = 0.95;
constexpr int kFullSymmetry = 0;  // symmetry_order's answer for such a part

// The largest n <= kMaxSymmetryOrder for which the part turned by every multiple of 360/n is
// nearer to itself than to its least similar turn: within a third of the way from the worst turn
// to a perfect match. 1 when it has no rotational symmetry, kFullSymmetry when every turn is alike.
int symmetry_order(const cv::Mat& templ, const cv::Mat& mask, cv::Point2f centre) {
  const cv::Mat care = mask.empty() ? cv::Mat(templ.size(), CV_8UC1, cv::Scalar(255)) : mask;
  std::vector<double> turned(360, 1.0);  // by whole degrees
  double worst = 1.0, worst_any = 1.0;
  for (int deg = 1; deg < 360; ++deg) {
    turned[static_cast<std::size_t>(deg)] = turned_similarity(templ, care, centre, deg);
    if (deg >= 5 && deg <= 355) worst = std::min(worst, turned[static_cast<std::size_t>(deg)]);
    worst_any = std::min(worst_any, turned[static_cast<std::size_t>(deg)]);
  }
  if (worst_any >= kFullSymmetryNcc) return kFullSymmetry;
  const double alike = std::max(0.8, 1.0 - (1.0 - worst) / 3.0);
  for (int n = kMaxSymmetryOrder; n >= 2; --n) {
    bool symmetric = true;
    for (int k = 1; k < n && symmetric; ++k)
      symmetric = turned[static_cast<std::size_t>(std::lround(360.0 * k / n)) % 360] >= alike;
    if (symmetric) return n;
  }
  return 1;
}

// Half the search range that covers one period of an n-fold symmetric part, with a degree of
// overlap so a part lying right at the period's edge is still found.
double half_period_deg(int order) {
  if (order == kFullSymmetry) return 0.0;
  return order <= 1 ? 180.0 : std::min(180.0, 180.0 / order + 1.0);
}

// An elongated part lying near an axis of the belt (a can across it) is turned upright before it
// is cropped, so the recipe's angle 0 is the belt's axis rather than the first sample's tilt: the
// angle the line reports, and the sizes measured along the template's axes, are then the belt's.
constexpr double kDeskewMaxDeg = 15.0;          // a part tilted more is not lying along an axis
constexpr double kDeskewMinElongation = 1.2;    // long over short axis: below, no long axis to use

// The turn (degrees, as cv::getRotationMatrix2D takes it) that brings the part's long axis, from
// the second moments of its silhouette, onto the nearest image axis; 0 when there is none.
double deskew_angle_deg(const cv::Mat& part_mask) {
  const cv::Moments m = cv::moments(part_mask, true);
  const double spread = std::sqrt(4.0 * m.mu11 * m.mu11 + (m.mu20 - m.mu02) * (m.mu20 - m.mu02));
  const double major = (m.mu20 + m.mu02 + spread) / 2.0, minor = (m.mu20 + m.mu02 - spread) / 2.0;
  if (minor <= 0.0 || std::sqrt(major / minor) < kDeskewMinElongation) return 0.0;
  const double axis_deg = 0.5 * std::atan2(2.0 * m.mu11, m.mu20 - m.mu02) * 180.0 / CV_PI;
  const double to_axis = axis_deg - 90.0 * std::round(axis_deg / 90.0);
  return std::abs(to_axis) <= kDeskewMaxDeg ? to_axis : 0.0;
}

struct Located {
  const TeachSample* sample;
  Segment seg;
  std::optional<vision::Match> match;
};

std::optional<vision::Match> locate(const vision::MatchModel& model, vision::Searcher& searcher,
                                    const Located& l) {
  vision::SearchParams sp;
  const cv::Size t = model.template_size();
  sp.roi = cv::Rect(l.seg.box.x - t.width / 4, l.seg.box.y - t.height / 4, l.seg.box.width + t.width / 2,
                    l.seg.box.height + t.height / 2) &
           cv::Rect(0, 0, l.sample->gray.cols, l.sample->gray.rows);
  sp.min_score = 0.3;
  const auto found = searcher.find(model, l.sample->gray, sp);
  if (found.empty()) return std::nullopt;
  return found.front();
}

// Largest defect (template px^2 scaled to image px) at threshold t over regions of at least
// min_area_px; 0 = none. The judged mask is the line's for a recipe whose smallest defect is
// judged_area_px (its small holes filled by that measure), so teach sees what the line will.
double largest_defect_px(const vision::MatchModel& model, const Located& l, double t, double min_area_px,
                         double judged_area_px) {
  vision::VerifyParams vp;
  vp.defect_threshold = t;
  vp.min_defect_area_px = min_area_px;
  vp.judged_mask = judged_mask(model, judged_area_px);
  double worst = 0.0;
  for (const auto& d : vision::verify(model, l.sample->gray, *l.match, vp).defects)
    worst = std::max(worst, d.area_px);
  return worst;
}

std::string fmt2(double v) {
  std::ostringstream o;
  o.setf(std::ios::fixed);
  o.precision(3);
  o << v;
  return o.str();
}

class Teacher {
 public:
  Teacher(const std::vector<TeachSample>& good, const std::vector<TeachSample>& bad, const TeachOptions& o)
      : o_(o), good_in_(good), bad_in_(bad) {}

  TeachResult run() {
    const bool ok = good_in_.size() >= 3 ? true : fail("at least 3 good samples, got " + std::to_string(good_in_.size()));
    if (ok && segment_all() && build_template() && set_thresholds()) judge_all();
    return std::move(res_);
  }

 private:
  bool fail(std::string why) {
    res_.error = std::move(why);
    res_.recipe.reset();
    return false;
  }

  cv::Rect roi_for(const cv::Mat& img) const {
    const cv::Rect whole(0, 0, img.cols, img.rows);
    return o_.roi ? (*o_.roi & whole) : whole;
  }

  bool segment_all() {
    for (const auto* set : {&good_in_, &bad_in_})
      for (const TeachSample& s : *set) {
        const bool is_good = set == &good_in_;
        if (s.gray.empty() || s.gray.type() != CV_8UC1) return fail(s.name + ": not an 8-bit gray image");
        const cv::Rect roi = roi_for(s.gray);
        if (roi.width < 16 || roi.height < 16) return fail(s.name + ": the ROI is outside the image");
        auto seg = segment_part(s.gray, roi);
        if (!seg) {
          if (is_good) return fail(s.name + ": no part found against the belt");
          bad_unfound_.push_back(s.name);  // a missing part is caught as no_match
          continue;
        }
        (is_good ? good_ : bad_).push_back({&s, *seg, std::nullopt});
      }
    return true;
  }

  // Template: the first good sample's crop; the golden template is the mean of every good sample
  // aligned onto it, the care mask their majority vote, eroded by a pixel.
  bool build_template() {
    const Located& ref = good_.front();
    cv::Rect box = ref.seg.box;
    for (const Located& l : good_) box.width = std::max(box.width, l.seg.box.width), box.height = std::max(box.height, l.seg.box.height);
    const int margin = 4;
    const cv::Point2d c = ref.seg.centroid;
    cv::Mat upright = ref.sample->gray, upright_mask = ref.seg.mask;
    deskew_deg_ = deskew_angle_deg(ref.seg.mask);
    if (deskew_deg_ != 0.0) {
      const cv::Mat turn = cv::getRotationMatrix2D(cv::Point2f(c), deskew_deg_, 1.0);
      cv::warpAffine(ref.sample->gray, upright, turn, upright.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
      cv::warpAffine(ref.seg.mask, upright_mask, turn, upright.size(), cv::INTER_NEAREST, cv::BORDER_CONSTANT,
                     cv::Scalar(0));
    }
    cv::Rect crop(static_cast<int>(std::lround(c.x - box.width / 2.0)) - margin,
                  static_cast<int>(std::lround(c.y - box.height / 2.0)) - margin, box.width + 2 * margin,
                  box.height + 2 * margin);
    crop &= cv::Rect(0, 0, ref.sample->gray.cols, ref.sample->gray.rows);
    if (crop.width < 8 || crop.height < 8) return fail(ref.sample->name + ": the part is too small");
    cv::Mat templ = upright(crop).clone();
    // The part's point: its silhouette's centroid, from the template's centre (the crop is whole
    // pixels, the centroid is not); turning upright keeps it where it was.
    origin_ = {c.x - crop.x - (crop.width - 1) / 2.0, c.y - crop.y - (crop.height - 1) / 2.0};
    cv::Mat mask = upright_mask(crop).clone();
    symmetry_ = symmetry_order(templ, mask, cv::Point2f(static_cast<float>(c.x - crop.x), static_cast<float>(c.y - crop.y)));
    // A symmetric part is aligned both over a full turn and over one period, and the one that
    // aligns the goods better is kept: a full turn can settle on mixed phases (a hex nut), while
    // one period cannot follow what breaks the symmetry (a gear's shading that turns with it).
    std::optional<Alignment> best;
    try {
      // A fully symmetric part is aligned without turning: any angle would fit it as well.
      best = align_goods(templ, mask, symmetry_ == kFullSymmetry ? 0.0 : 180.0);
      if (symmetry_ > 1) {
        std::optional<Alignment> period = align_goods(templ, mask, half_period_deg(symmetry_));
        if (period && (!best || period->worst_score > best->worst_score)) best = std::move(period);
      }
    } catch (const std::exception& e) {
      return fail(std::string("a trainable template, got: ") + e.what());
    }
    if (!best) return fail(unmatched_ + ": the part does not match the first good sample");
    aligned_range_ = best->range_deg;
    mask_dropped_ = best->mask_dropped;
    cv::Mat sum(templ.size(), CV_64F, cv::Scalar(0)), votes(templ.size(), CV_64F, cv::Scalar(0));
    double max_abs_angle = 0.0;
    for (std::size_t i = 0; i < good_.size(); ++i) {
      Located& l = good_[i];
      l.match = best->matches[i];
      max_abs_angle = std::max(max_abs_angle, std::abs(l.match->angle_deg));
      cv::Mat a, m;
      to_template_frame(l.sample->gray, *l.match, templ.size(), cv::INTER_LINEAR).convertTo(a, CV_64F);
      to_template_frame(l.seg.mask, *l.match, templ.size(), cv::INTER_NEAREST).convertTo(m, CV_64F, 1.0 / 255.0);
      sum += a;
      aligned_.push_back(a);
      votes += m;
    }
    // The part's point: the centroid of the good samples' silhouettes, aligned (their mean blurs
    // each one's segmentation error), from the template's centre.
    const cv::Moments mv = cv::moments(votes);
    if (mv.m00 > 0)
      origin_ = {mv.m10 / mv.m00 - (templ.cols - 1) / 2.0, mv.m01 / mv.m00 - (templ.rows - 1) / 2.0};
    sum /= static_cast<double>(good_.size());
    sum.convertTo(golden_, CV_8U);
    learn_belt(votes);
    mask_ = votes > 0.5 * static_cast<double>(good_.size());
    cv::erode(mask_, mask_, cv::getStructuringElement(cv::MORPH_ELLIPSE, {3, 3}));
    drop_unstable_pixels();
    if (cv::countNonZero(mask_) < 32) return fail("a part mask agreed on by the good samples, got almost none");
    // Rotation range: what the good samples showed (parts that keep their orientation, like a
    // can lying across the belt), else a full turn, or one period of a symmetric part.
    const double learned = max_abs_angle <= 15.0 ? std::max(5.0, 1.5 * max_abs_angle + 2.0) : 180.0;
    angle_range_ = o_.angle_range_deg ? *o_.angle_range_deg : std::min(learned, aligned_range_);
    return true;
  }

  // Where every good sample showed the belt (no good's silhouette, which segment_part widens by
  // 3 px, reached): inside the part's outline, its through-holes, which the line checks for belt
  // (a hole not drilled is metal there, and the score, blind to don't-care pixels, passes it);
  // outside, the belt around the part they are compared with. Holes under kMinHolePx (after a
  // pixel's erosion against sampling) are too small to judge.
  static constexpr int kMinHolePx = 16;
  static constexpr int kMinBeltAroundPx = 32;
  void learn_belt(const cv::Mat& votes) {
    const cv::Mat silhouette = votes > 0.5 * static_cast<double>(good_.size()), none = votes < 0.5;
    cv::Mat outline = silhouette.clone();
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(silhouette.clone(), contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
    cv::drawContours(outline, contours, -1, cv::Scalar(255), cv::FILLED);
    cv::Mat holes = outline & none, around = ~outline & none;
    cv::erode(holes, holes, cv::getStructuringElement(cv::MORPH_ELLIPSE, {3, 3}));
    cv::Mat labels, stats, centroids;
    const int n = cv::connectedComponentsWithStats(holes, labels, stats, centroids, 8, CV_32S);
    for (int i = 1; i < n; ++i)
      if (stats.at<int>(i, cv::CC_STAT_AREA) < kMinHolePx) holes.setTo(0, labels == i);
    holes_ = 0;
    belt_ = cv::Mat();
    if (cv::countNonZero(around) < kMinBeltAroundPx || cv::countNonZero(holes) == 0) return;
    belt_ = cv::Mat::zeros(votes.size(), CV_8UC1);
    belt_.setTo(128, around);
    belt_.setTo(255, holes);
    for (int i = 1; i < n; ++i) holes_ += stats.at<int>(i, cv::CC_STAT_AREA) >= kMinHolePx ? 1 : 0;
  }

  struct Alignment {
    double range_deg = 180.0;
    bool mask_dropped = false;
    std::vector<vision::Match> matches;  // one per good sample
    double worst_score = 1.0;
  };

  // Every good sample located with the first one's crop as template, searched over +-range_deg;
  // empty (and unmatched_ names it) when one of them is not found.
  std::optional<Alignment> align_goods(const cv::Mat& templ, const cv::Mat& mask, double range_deg) {
    vision::ModelParams p;
    // Aligning wants each good's pose only, under whatever light each sample was taken in: NCC,
    // gain and offset invariant, whatever the recipe's method (raw L1 or L2 lost a good whose
    // light differed from the first sample's before any threshold was set).
    p.method = vision::ScoreMethod::ncc;
    p.angle_min_deg = -range_deg;
    p.angle_max_deg = range_deg;
    Alignment a;
    a.range_deg = range_deg;
    vision::MatchModel model = vision::MatchModel::train(templ, mask, p);
    // The care mask must not stop the matcher finding the part in the very image it was cut
    // from; when it does, the whole rectangle is used (and the summary says so).
    if (!locate(model, searcher_, good_.front())) {
      a.mask_dropped = true;
      model = vision::MatchModel::train(templ, cv::Mat(), p);
    }
    for (const Located& l : good_) {
      const auto m = locate(model, searcher_, l);
      if (!m) {
        unmatched_ = l.sample->name;
        return std::nullopt;
      }
      a.matches.push_back(*m);
      a.worst_score = std::min(a.worst_score, m->score);
    }
    return a;
  }

  bool set_thresholds() {
    recipes::Recipe& r = recipe_;
    r.name = o_.name;
    r.number = o_.number;
    r.method = o_.method;
    r.angle_min_deg = 0.0 - angle_range_;  // +0 for a part searched without turning
    r.angle_max_deg = angle_range_;
    r.template_image = golden_;
    r.template_mask = mask_;
    r.template_belt = belt_;
    r.template_px_per_mm = o_.px_per_mm;
    r.light = o_.light;
    r.light_normalized = o_.light_normalized && r.method != recipes::MatchMethod::ncc;
    r.origin_x_px = std::round(origin_.x * 1000.0) / 1000.0;
    r.origin_y_px = std::round(origin_.y * 1000.0) / 1000.0;
    r.min_defect_area_mm2 = o_.min_defect_area_mm2;
    r.max_parts_in_view = 4;
    vision::ModelParams p;
    p.method = to_score_method(r.method);
    p.angle_min_deg = r.angle_min_deg;
    p.angle_max_deg = r.angle_max_deg;
    p.light_normalized = r.light_normalized;
    try {
      if (mask_dropped_) mask_ = cv::Mat();
      model_ = vision::MatchModel::train(golden_, mask_, p);
      for (auto* set : {&good_, &bad_})
        for (Located& l : *set) l.match = locate(model_, searcher_, l);
      const bool all_found = std::all_of(good_.begin(), good_.end(), [](const Located& l) { return l.match.has_value(); });
      if (!all_found && !mask_.empty()) {
        mask_dropped_ = true;
        mask_ = cv::Mat();
        model_ = vision::MatchModel::train(golden_, mask_, p);
        for (auto* set : {&good_, &bad_})
          for (Located& l : *set) l.match = locate(model_, searcher_, l);
      }
      r.template_mask = mask_;
    } catch (const std::exception& e) {
      return fail(std::string("a trainable golden template, got: ") + e.what());
    }
    // Scores of the good samples.
    double worst_good = 1.0, mean = 0.0, sq = 0.0;
    for (const Located& l : good_) {
      if (!l.match) return fail(l.sample->name + ": good sample not found with the golden template");
      worst_good = std::min(worst_good, l.match->score), mean += l.match->score;
    }
    mean /= static_cast<double>(good_.size());
    for (const Located& l : good_) sq += std::pow(l.match->score - mean, 2);
    const double sd = std::sqrt(sq / static_cast<double>(good_.size()));
    res_.worst_good_score = worst_good;
    // Each good sample is judged against the golden template made WITHOUT it (leave one out):
    // a sample inside the mean flatters itself, and the line only sees parts it was not taught on.
    const cv::Mat sum = golden_sum();
    std::vector<vision::MatchModel> held;
    std::vector<Located> held_loc;
    for (std::size_t i = 0; i < good_.size(); ++i) {
      cv::Mat others;
      cv::Mat((sum - aligned_[i]) / static_cast<double>(good_.size() - 1)).convertTo(others, CV_8U);
      held.push_back(vision::MatchModel::train(others, mask_, p));
      Located lo = good_[i];
      lo.match = locate(held.back(), searcher_, good_[i]);
      if (!lo.match) {  // the others' template misses it (symmetric parts): judge it in-sample
        held.back() = model_;
        lo.match = good_[i].match;
      }
      held_loc.push_back(lo);
    }
    // The held-out goods under the ends of the light range too: verify fits gain and offset, but
    // vignetting leaves a slope across the part that the fit does not undo, and a good under it
    // must stay clean at the threshold chosen (the line's light, not the samples', decides).
    const std::vector<TeachSample> lit = light_variants();
    std::vector<std::pair<std::size_t, Located>> held_lit;  // (held model, the relit good)
    for (std::size_t k = 0; k < lit.size(); ++k) {
      const std::size_t i = k / kLightVariants;
      Located v = held_loc[i];
      v.sample = &lit[k];
      v.match = locate(held[i], searcher_, v);
      if (v.match) held_lit.emplace_back(i, v);
    }
    // Bad samples the score alone catches (clearly below every good) need no defect.
    const double score_floor = worst_good - std::max(0.03, 2.0 * sd);
    std::vector<const Located*> need_defect;
    for (const Located& l : bad_)
      if (l.match && l.match->score >= score_floor) need_defect.push_back(&l);
    // Defect threshold and area together: over a grid of thresholds, the largest deviation region
    // on any (held-out) good against the smallest largest-region of the bads that need a defect;
    // the threshold with the widest ratio wins, the area goes between the two.
    const double ppm2 = o_.px_per_mm * o_.px_per_mm;
    const double floor_mm2 = o_.min_defect_area_mm2;
    // Thresholds where the goods are clean (largest region under half the minimum area) and
    // where every bad that needs it still shows a region of 1.3 times the minimum area; the defect
    // threshold goes a third of the way into the overlap.
    std::vector<double> ts, gs, bs;
    for (double t = 10.0; t <= 160.0; t += 2.0) {
      double g = 0.0, b = need_defect.empty() ? 0.0 : 1e18;
      for (std::size_t i = 0; i < held_loc.size(); ++i)
        g = std::max(g, largest_defect_px(held[i], held_loc[i], t, 1.0, floor_mm2 * ppm2) / ppm2);
      for (const auto& [i, v] : held_lit) g = std::max(g, largest_defect_px(held[i], v, t, 1.0, floor_mm2 * ppm2) / ppm2);
      for (const Located* l : need_defect) b = std::min(b, largest_defect_px(model_, *l, t, 1.0, floor_mm2 * ppm2) / ppm2);
      ts.push_back(t), gs.push_back(g), bs.push_back(b);
    }
    std::optional<std::size_t> lo, hi;
    for (std::size_t k = 0; k < ts.size(); ++k) {
      if (!lo && gs[k] < 0.5 * floor_mm2) lo = k;
      if (bs[k] >= 1.3 * floor_mm2) hi = k;
    }
    r.min_defect_area_mm2 = floor_mm2;
    std::size_t pick = ts.size() - 1;
    if (need_defect.empty()) {
      // No bad sample to aim at: keep a margin above the goods' own variation.
      pick = lo.value_or(ts.size() - 1);
      r.defect_threshold = std::min(255.0, std::ceil(ts[pick] * 1.2 + 4.0));
    } else if (lo && hi && *hi >= *lo) {
      // A third of the way from where the goods are clean: the line's defects come weaker than
      // the few bad samples taught (a shallow dent), and the middle of a wide range misses them.
      pick = *lo + (*hi - *lo) / 3;
      r.defect_threshold = ts[pick];
      res_.bad_caught_up_to_gray = bs[pick];
    } else {
      pick = lo.value_or(ts.size() - 1);  // cannot separate by defects: judge_all will say so
      r.defect_threshold = ts[pick];
      res_.bad_caught_up_to_gray = bs[pick];
    }
    const double best_g = gs[pick];
    const double best_ratio = bs[pick] / std::max(gs[pick], 0.5 * floor_mm2);
    if (lo) res_.good_clean_from_t = ts[*lo];
    if (hi) res_.bad_caught_to_t = ts[*hi];
    res_.good_clean_from_gray = best_g;
    res_.defect_ratio = best_ratio;
    // Score: below the worst good, above the best bad that no defect catches.
    const double min_area_px = r.min_defect_area_mm2 * ppm2;
    for (const Located& l : bad_) {
      const bool caught = l.match && largest_defect_px(model_, l, r.defect_threshold, min_area_px, min_area_px) > 0.0;
      if (l.match && !caught) res_.best_bad_score = std::max(res_.best_bad_score.value_or(-1.0), l.match->score);
    }
    const bool score_splits = res_.best_bad_score && *res_.best_bad_score < worst_good;
    r.min_score = score_splits ? (worst_good + *res_.best_bad_score) / 2.0
                               : worst_good - std::max(0.05, 3.0 * sd);
    r.min_score = std::clamp(std::round(r.min_score * 1000.0) / 1000.0, 0.3, 0.99);
    if (!hold_light(r)) return false;
    // Size: the median of the good samples, tolerance from their spread.
    std::vector<double> xs, ys;
    for (const Located& l : good_) {
      const auto v = vision::verify(model_, l.sample->gray, *l.match, {});
      xs.push_back(v.size_along_px / o_.px_per_mm);
      ys.push_back(v.size_across_px / o_.px_per_mm);
    }
    auto median = [](std::vector<double> v) {
      std::sort(v.begin(), v.end());
      return v[v.size() / 2];
    };
    r.size_x_mm = std::round(median(xs) * 100.0) / 100.0;
    r.size_y_mm = std::round(median(ys) * 100.0) / 100.0;
    double dev = 0.0;
    for (std::size_t i = 0; i < xs.size(); ++i)
      dev = std::max({dev, std::abs(xs[i] - r.size_x_mm), std::abs(ys[i] - r.size_y_mm)});
    // The spread between samples is a sample of the line's spread (hence 3x); the wobble is
    // already an extreme (a fifth more for margin).
    const double wobble = size_wobble_mm();
    res_.size_wobble_mm = wobble;
    r.size_tolerance_mm = std::round(std::max({1.0, 3.0 * dev, 1.2 * wobble}) * 100.0) / 100.0;
    return true;
  }

  // Every good sample under the recipe's light range (each end of the gain, the offset either
  // way, with and without vignetting about the image centre) must still match above min_score:
  // min_score comes down to the worst of them (less a margin) while it stays above every bad that
  // only the score catches; otherwise the recipe cannot hold that light, and teach says so.
  bool hold_light(recipes::Recipe& r) {
    double worst = 1.0;
    std::string worst_name;
    for (const Located& l : good_)
      for (double gain : {r.light.gain_min, r.light.gain_max})
        for (double offset : {-r.light.offset_gray, r.light.offset_gray})
          for (double vignetting : {0.0, r.light.vignetting}) {
            const cv::Mat lit = relit(l.sample->gray, gain, offset, vignetting);
            Located v = l;
            TeachSample relit_sample{l.sample->name, lit};
            v.sample = &relit_sample;
            const auto m = locate(model_, searcher_, v);
            const double score = m ? m->score : 0.0;
            if (score < worst) worst = score, worst_name = l.sample->name;
          }
    res_.worst_good_under_light = worst;
    // The margin teach keeps below the worst good when no bad sets the score (0.05).
    const double wanted = std::round((worst - 0.05) * 1000.0) / 1000.0;
    if (wanted >= r.min_score) return true;
    if (res_.best_bad_score && wanted <= *res_.best_bad_score) {
      // The score cannot both pass every good under that light and catch that bad: keep catching
      // the bad (min_score stays) and say so plainly.
      res_.light_warning = worst_name + " scores " + fmt2(worst) + " under the light range, not above the best bad's " +
                           fmt2(*res_.best_bad_score) + ": the recipe holds a narrower light range" +
                           (r.method != recipes::MatchMethod::ncc && !r.light_normalized
                                ? " (l1/l2 with the light normalised may hold it)"
                                : "");
      return true;
    }
    r.min_score = std::max(0.3, wanted);
    return true;
  }

  // Each good sample (in order) under the light range's ends that leave a slope across the part:
  // the lowest and the highest gain, each with the range's vignetting.
  static constexpr std::size_t kLightVariants = 2;
  std::vector<TeachSample> light_variants() const {
    std::vector<TeachSample> out;
    for (const Located& l : good_)
      for (double gain : {o_.light.gain_min, o_.light.gain_max})
        out.push_back({l.sample->name, relit(l.sample->gray, gain, 0.0, o_.light.vignetting)});
    return out;
  }

  // The sample under other light. Vignetting falls off from the centre of a frame at least
  // 640x480 whose corner the sample's centre is: a part in a corner of the view meets the steepest
  // falloff, a slope across it that gain and offset do not undo.
  static cv::Mat relit(const cv::Mat& gray, double gain, double offset, double vignetting) {
    cv::Mat f;
    gray.convertTo(f, CV_32F, gain, offset);
    const double hw = std::max(gray.cols, 640) / 2.0, hh = std::max(gray.rows, 480) / 2.0;
    const double cx = (gray.cols - 1) / 2.0 - hw, cy = (gray.rows - 1) / 2.0 - hh, rc2 = hw * hw + hh * hh;
    if (vignetting > 0)
      for (int y = 0; y < f.rows; ++y)
        for (int x = 0; x < f.cols; ++x)
          f.at<float>(y, x) *= static_cast<float>(1.0 - vignetting * ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / rc2);
    cv::Mat out;
    f.convertTo(out, CV_8U);
    return out;
  }

  // The size the line measures (vision::verify) is the part's extent where it differs from the
  // belt by a quarter of its contrast. Where an outline fades into the belt (a can's shaded lids)
  // that extent jumps when the contrast changes a little (another label phase, other light):
  // eight samples may all fall on one side. The golden template is measured at thresholds a
  // fifth below and above the quarter; returns the largest change, mm.
  double size_wobble_mm() const {
    const cv::Size2d at = extent_px(golden_, mask_, 0.25);
    double worst = 0.0;
    for (double fraction : {0.2, 0.3}) {
      const cv::Size2d e = extent_px(golden_, mask_, fraction);
      worst = std::max({worst, std::abs(e.width - at.width), std::abs(e.height - at.height)});
    }
    return worst / o_.px_per_mm;
  }

  // The same Inspector the line runs decides every sample.
  void judge_all() {
    calibration::BeltFrame frame;
    frame.px_per_mm = o_.px_per_mm;
    Inspector inspector(recipe_, frame);
    std::vector<std::string> wrong;
    for (auto* set : {&good_, &bad_})
      for (const Located& l : *set) {
        const bool is_good = set == &good_;
        const Inspection in = inspector.inspect(l.sample->gray, l.seg.box);
        SampleReport s;
        s.name = l.sample->name;
        s.good = is_good;
        s.found = true;
        s.score = in.score;
        for (const auto& d : in.defects) s.defect_mm2 = std::max(s.defect_mm2, d.area_mm2);
        s.size_x_mm = in.size_along_mm;
        s.size_y_mm = in.size_across_mm;
        s.verdict = in.verdict;
        if (s.verdict.accept != is_good)
          wrong.push_back(s.name + (is_good ? " (good) rejected: " + std::string(to_string(in.verdict.reason)) : " (bad) accepted"));
        res_.samples.push_back(s);
      }
    for (const auto& n : bad_unfound_) {
      SampleReport s;
      s.name = n;
      s.good = false;
      s.verdict = {false, Reason::no_match};
      res_.samples.push_back(s);
    }
    res_.summary = summary();
    if (!wrong.empty()) {
      std::string w;
      for (const auto& x : wrong) w += "\n  " + x;
      res_.error = "a recipe that judges every sample right; cannot separate them:" + w;
      return;
    }
    res_.recipe = recipe_;
  }

  std::string summary() const {
    std::ostringstream o;
    const auto& r = recipe_;
    o << "template " << r.template_image.cols << "x" << r.template_image.rows << " px, angle +-"
      << angle_range_ << " deg"
      << (symmetry_ > 1 ? " (" + std::to_string(symmetry_) + "-fold symmetric, aligned over " +
                              (aligned_range_ < 180.0 ? "one period)" : "a full turn)")
          : symmetry_ == kFullSymmetry ? " (symmetric under every turn: no angle search, angle reported as 0)"
                                       : " (no rotational symmetry)")
      << (deskew_deg_ != 0.0 ? ", template turned upright by " + fmt2(deskew_deg_) + " deg" : "")
      << ", size " << r.size_x_mm << " x " << r.size_y_mm << " mm +- "
      << r.size_tolerance_mm << " (wobble " << fmt2(res_.size_wobble_mm) << ")" << (dropped_px_ > 0 && !mask_dropped_ ? ", " + std::to_string(dropped_px_) + " unstable px made don't-care" : "")
      << (mask_dropped_ ? ", no care mask (the matcher did not locate the part with it)" : "")
      << (holes_ > 0 ? ", " + std::to_string(holes_) + " through-hole" + (holes_ > 1 ? "s" : "") + " (the belt must show)" : "")
      << "\n";
    o << "search: " << model_.description() << "\n";
    o << "score: worst good " << fmt2(res_.worst_good_score);
    if (res_.best_bad_score) o << ", best bad not caught by a defect " << fmt2(*res_.best_bad_score)
                               << " (margin " << fmt2(res_.worst_good_score - *res_.best_bad_score) << ")";
    o << ", worst good under the light range (gain " << fmt2(r.light.gain_min) << ".." << fmt2(r.light.gain_max)
      << ", offset +-" << fmt2(r.light.offset_gray) << ", vignetting " << fmt2(r.light.vignetting) << ") "
      << fmt2(res_.worst_good_under_light) << (r.light_normalized ? ", light normalised" : "") << " -> min_score "
      << r.min_score << "\n";
    if (!res_.light_warning.empty()) o << "light: " << res_.light_warning << "\n";
    o << "defect: at " << r.defect_threshold << " gray levels the largest region on a held-out good (also under the light range) is "
      << fmt2(res_.good_clean_from_gray) << " mm^2";
    if (res_.bad_caught_up_to_gray)
      o << ", on the weakest bad " << fmt2(*res_.bad_caught_up_to_gray) << " mm^2 (margin x" << fmt2(res_.defect_ratio) << ")";
    if (res_.good_clean_from_t) o << "; goods clean from " << *res_.good_clean_from_t;
    if (res_.bad_caught_to_t) o << ", bads caught up to " << *res_.bad_caught_to_t << " gray levels";
    o << " -> defect_threshold " << r.defect_threshold << ", min_defect_area " << r.min_defect_area_mm2 << " mm^2\n";
    for (const auto& s : res_.samples)
      o << "  " << (s.good ? "good " : "bad  ") << s.name << ": score " << fmt2(s.score) << ", defect "
        << fmt2(s.defect_mm2) << " mm^2, size " << fmt2(s.size_x_mm) << " x " << fmt2(s.size_y_mm)
        << " mm -> " << (s.verdict.accept ? "accept" : std::string("reject ") + to_string(s.verdict.reason)) << "\n";
    return o.str();
  }

  TeachOptions o_;
  const std::vector<TeachSample>& good_in_;
  const std::vector<TeachSample>& bad_in_;
  std::vector<Located> good_, bad_;
  std::vector<std::string> bad_unfound_;
  vision::Searcher searcher_;
  vision::MatchModel model_;
  cv::Mat golden_, mask_;
  cv::Mat belt_;   // the recipe's belt mask (through-holes 255, belt around 128); empty: no holes
  int holes_ = 0;  // through-holes in it
  double angle_range_ = 180.0;
  int symmetry_ = 1;  // order of the part's rotational symmetry (kFullSymmetry: every turn)
  cv::Point2d origin_;  // the part's point from the template's centre, template px
  double deskew_deg_ = 0.0;  // the first good sample turned by this to make the template upright
  double aligned_range_ = 180.0;  // the search range the goods were aligned with
  std::string unmatched_;         // the good sample the alignment did not find
  bool mask_dropped_ = false;
  int dropped_px_ = 0;  // care pixels dropped as unstable across the good samples
  std::vector<cv::Mat> aligned_;  // each good sample in the template frame, CV_64F

  // Pixels where the good samples disagree after a gain/offset fit (a specular highlight that
  // clips at some lighting, belt seen through a gap) are no evidence of a defect: don't care.
  void drop_unstable_pixels() {
    cv::Mat g64;
    golden_.convertTo(g64, CV_64F);
    cv::Mat worst = cv::Mat::zeros(golden_.size(), CV_64F), clipped = cv::Mat::zeros(golden_.size(), CV_8U);
    std::vector<double> gv;
    for (int y = 0; y < g64.rows; ++y)
      for (int x = 0; x < g64.cols; ++x)
        if (mask_.at<unsigned char>(y, x)) gv.push_back(g64.at<double>(y, x));
    for (const cv::Mat& a : aligned_) {
      std::vector<double> av;
      for (int y = 0; y < a.rows; ++y)
        for (int x = 0; x < a.cols; ++x)
          if (mask_.at<unsigned char>(y, x)) av.push_back(a.at<double>(y, x));
      double sx = 0, sy = 0, sxx = 0, sxy = 0;
      const double n = static_cast<double>(gv.size());
      for (std::size_t k = 0; k < gv.size(); ++k) sx += gv[k], sy += av[k], sxx += gv[k] * gv[k], sxy += gv[k] * av[k];
      const double den = n * sxx - sx * sx;
      const double gain = den > 0 ? (n * sxy - sx * sy) / den : 1.0, off = (sy - gain * sx) / n;
      cv::Mat r = cv::abs(a - (g64 * gain + off));
      worst = cv::max(worst, r);
      clipped |= (a >= 250.0);
    }
    std::vector<double> w;
    for (int y = 0; y < worst.rows; ++y)
      for (int x = 0; x < worst.cols; ++x)
        if (mask_.at<unsigned char>(y, x)) w.push_back(worst.at<double>(y, x));
    if (w.empty()) return;
    std::nth_element(w.begin(), w.begin() + static_cast<long>(w.size() / 2), w.end());
    const double limit = std::max(12.0, 4.0 * w[w.size() / 2]);
    cv::Mat unstable = (worst > limit) | clipped;
    // A neighbour of an unstable pixel goes too, unless it is itself clearly stable (within half
    // the limit on every good): the belt ring around a part and through its bore is always
    // unstable once the goods align well, and a blind dilation of it stripped the part's outline
    // from the mask - a hex nut was then located by the shading of its face alone, 1.5 px and
    // 10 degrees off wherever the line's vignetting tilted that shading.
    cv::Mat near_unstable;
    cv::dilate(unstable, near_unstable, cv::getStructuringElement(cv::MORPH_ELLIPSE, {5, 5}));
    unstable |= near_unstable & (worst > 0.5 * limit);
    dropped_px_ = cv::countNonZero(mask_ & unstable);
    mask_.setTo(0, unstable);
  }

  cv::Mat golden_sum() const {
    cv::Mat s = cv::Mat::zeros(golden_.size(), CV_64F);
    for (const auto& a : aligned_) s += a;
    return s;
  }  // the matcher could not use the care mask
  recipes::Recipe recipe_;
  TeachResult res_;
};

}  // namespace

std::optional<cv::Rect> find_part_box(const cv::Mat& gray) {
  if (gray.empty() || gray.type() != CV_8UC1 || gray.cols < 16 || gray.rows < 16) return std::nullopt;
  auto s = segment_part(gray, cv::Rect(0, 0, gray.cols, gray.rows));
  if (!s) return std::nullopt;
  return s->box;
}

TeachResult teach_recipe(const std::vector<TeachSample>& good, const std::vector<TeachSample>& bad,
                         const TeachOptions& options) {
  try {
    return Teacher(good, bad, options).run();
  } catch (const std::exception& e) {
    TeachResult r;
    r.error = std::string("teaching failed: ") + e.what();
    return r;
  }
}

std::string write_recipe_folder(const recipes::Recipe& recipe, const fs::path& folder,
                                const std::string& readme) {
  std::error_code ec;
  // Written into a staging folder NAME (the loader wants the folder's name), loaded back, and
  // only then moved into place.
  const fs::path staging = folder.parent_path() / ("." + recipe.name + ".teach-tmp");
  const fs::path stage = staging / recipe.name;
  fs::remove_all(staging, ec);
  fs::create_directories(stage, ec);
  if (ec) return "cannot create " + stage.string() + ": " + ec.message();
  recipes::Recipe r = recipe;
  r.template_image_file = "template.png";
  r.template_mask_file = r.template_mask.empty() ? fs::path() : fs::path("mask.png");
  r.template_belt_file = r.template_belt.empty() ? fs::path() : fs::path("belt.png");
  bool ok = cv::imwrite((stage / "template.png").string(), r.template_image);
  if (!r.template_mask.empty()) ok = ok && cv::imwrite((stage / "mask.png").string(), r.template_mask);
  if (!r.template_belt.empty()) ok = ok && cv::imwrite((stage / "belt.png").string(), r.template_belt);
  std::ofstream((stage / "recipe.yaml")) << "# Taught by `cell teach`; see README.md.\n" << recipes::to_yaml(r);
  std::ofstream((stage / "README.md")) << readme;
  auto loaded = recipes::load_recipe(stage);
  if (!ok || !loaded) {
    const std::string why = ok ? "the written recipe does not load: " + loaded.error().message()
                               : "cannot write the template images in " + stage.string();
    fs::remove_all(staging, ec);
    return why;
  }
  fs::remove_all(folder, ec);
  fs::rename(stage, folder, ec);
  const std::string why = ec ? "cannot move the recipe into " + folder.string() + ": " + ec.message() : "";
  fs::remove_all(staging, ec);
  return why;
}

}  // namespace cell::app
