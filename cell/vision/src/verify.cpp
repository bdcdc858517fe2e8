// Golden-template verification (see verify.hpp for the per-pixel rule).
#include "cell/vision/verify.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <numbers>
#include <stdexcept>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "kernels.hpp"

namespace cell::vision {
namespace {

// Affine map template px -> image px for a match (rotation about the template centre).
cv::Matx23d template_to_image(const MatchModel& model, const Match& m) {
  const cv::Size ts = model.template_size();
  const double ctx = (ts.width - 1) / 2.0, cty = (ts.height - 1) / 2.0;
  const double rad = m.angle_deg * std::numbers::pi / 180.0;
  const double c = std::cos(rad) * m.scale, s = std::sin(rad) * m.scale;
  return {c, s, m.center_px.x - (c * ctx + s * cty), -s, c, m.center_px.y - (-s * ctx + c * cty)};
}

struct Aligned {
  cv::Mat part;       // CV_8U, the image resampled into the template frame
  cv::Mat deviation;  // CV_32F, edge-fair deviation, 0 outside the judged care pixels
  cv::Mat defect;     // CV_8U, 255 where deviation > tolerance (only when a tolerance was given)
  cv::Mat seen;       // CV_8U, 255 where the frame shows the pixel; empty when it shows them all
  double gain = 1, offset = 0, ncc = 0;
};

}  // namespace

// What does not change from part to part: the care masks (eroded by the edge margin) and the range
// the template takes within one pixel.
struct Verifier::Prepared {
  MatchModel model;
  VerifyParams params;
  cv::Mat fit_care;     // model mask, eroded: the gain/offset fit and the score
  cv::Mat judged_care;  // judged mask (or the model's), eroded: the deviations
  cv::Mat tmax, tmin;   // 3x3 max and min of the template
  // From the belt mask: each through-hole's pixels (template px) and box, and the belt around the part.
  std::vector<std::vector<cv::Point>> holes;
  std::vector<cv::Rect> hole_boxes;
  std::vector<cv::Point> belt_around;
};

namespace {

cv::Mat eroded(const cv::Mat& mask, int margin_px) {
  if (margin_px <= 0) return mask.clone();
  cv::Mat out;
  cv::erode(mask, out, cv::Mat(), cv::Point(-1, -1), margin_px, cv::BORDER_CONSTANT, cv::Scalar(0));
  return out;
}

// The template pixels whose image point the frame holds (within half a pixel of it), where the
// template's box, turned, reaches out of the frame: the warp fills the rest by replicating the
// frame's edge, which is no view of the part or of the belt. Empty when the box lies in the frame.
cv::Mat seen_pixels(const cv::Matx23d& fwd, cv::Size ts, cv::Size image) {
  auto in_frame = [&](double x, double y) {
    const double u = fwd(0, 0) * x + fwd(0, 1) * y + fwd(0, 2), v = fwd(1, 0) * x + fwd(1, 1) * y + fwd(1, 2);
    return u >= -0.5 && v >= -0.5 && u <= image.width - 0.5 && v <= image.height - 0.5;
  };
  const double xm = ts.width - 1, ym = ts.height - 1;
  if (in_frame(0, 0) && in_frame(xm, 0) && in_frame(0, ym) && in_frame(xm, ym)) return {};
  cv::Mat seen(ts, CV_8UC1);
  for (int y = 0; y < ts.height; ++y) {
    std::uint8_t* r = seen.ptr<std::uint8_t>(y);
    for (int x = 0; x < ts.width; ++x) r[x] = in_frame(x, y) ? 255 : 0;
  }
  return seen;
}

// threshold < 0: no defect mask (learning). learned: optional CV_32F per-pixel tolerance.
Aligned align(const Verifier::Prepared& pr, const cv::Mat& image8u, const Match& m, double threshold = -1,
              const cv::Mat& learned = cv::Mat()) {
  CV_Assert(image8u.type() == CV_8UC1);
  const MatchModel& model = pr.model;
  Aligned a;
  const cv::Matx23d fwd = template_to_image(model, m);
  const float w[6] = {static_cast<float>(fwd(0, 0)), static_cast<float>(fwd(0, 1)), static_cast<float>(fwd(0, 2)),
                      static_cast<float>(fwd(1, 0)), static_cast<float>(fwd(1, 1)), static_cast<float>(fwd(1, 2))};
  a.part.create(model.template_size(), CV_8UC1);
  detail::best_kernels().warp_bilinear(image8u, w, a.part);
  a.seen = seen_pixels(fwd, a.part.size(), image8u.size());

  // Least-squares gain/offset of the template onto the part over the care pixels (integer sums).
  const cv::Mat& t = model.templ();
  std::int64_t n = 0, st = 0, sa = 0, stt = 0, sta = 0, saa = 0;
  for (int y = 0; y < t.rows; ++y) {
    const std::uint8_t* tr = t.ptr<std::uint8_t>(y);
    const std::uint8_t* ar = a.part.ptr<std::uint8_t>(y);
    const std::uint8_t* cr = pr.fit_care.ptr<std::uint8_t>(y);
    // One row's sums fit 32 bits (255^2 per pixel, rows far below 33 000 px): they vectorise.
    std::int32_t rn = 0, rt = 0, ra = 0, rtt = 0, rta = 0, raa = 0;
    for (int x = 0; x < t.cols; ++x) {
      const std::int32_t c = cr[x] ? 1 : 0, tv = tr[x] * c, av = ar[x] * c;
      rn += c;
      rt += tv;
      ra += av;
      rtt += tv * tv;
      rta += tv * av;
      raa += av * av;
    }
    n += rn;
    st += rt;
    sa += ra;
    stt += rtt;
    sta += rta;
    saa += raa;
  }
  const double dn = static_cast<double>(std::max<std::int64_t>(n, 1));
  const double vt = static_cast<double>(stt) - static_cast<double>(st) * static_cast<double>(st) / dn;
  const double va = static_cast<double>(saa) - static_cast<double>(sa) * static_cast<double>(sa) / dn;
  const double cov = static_cast<double>(sta) - static_cast<double>(st) * static_cast<double>(sa) / dn;
  a.gain = vt > 0 ? cov / vt : 1.0;
  a.offset = n > 0 ? (static_cast<double>(sa) - a.gain * static_cast<double>(st)) / dn : 0.0;
  a.ncc = vt > 0 && va > 0 ? cov / std::sqrt(vt * va) : 0.0;

  // Edge-fair deviation: distance from the part's value to the range the fitted template takes
  // within one pixel. For gain >= 0 that range is gain * [min3x3 T, max3x3 T] + offset.
  const cv::Mat& tmax = a.gain < 0 ? pr.tmin : pr.tmax;
  const cv::Mat& tmin = a.gain < 0 ? pr.tmax : pr.tmin;
  a.deviation.create(t.size(), CV_32F);
  const bool judge = threshold >= 0;
  if (judge) a.defect.create(t.size(), CV_8U);
  const float g = static_cast<float>(a.gain), o = static_cast<float>(a.offset), thr = static_cast<float>(threshold);
  const float inv_gain = 1.0f / std::max(0.1f, std::abs(g));
  for (int y = 0; y < t.rows; ++y) {
    const std::uint8_t* hi = tmax.ptr<std::uint8_t>(y);
    const std::uint8_t* lo = tmin.ptr<std::uint8_t>(y);
    const std::uint8_t* ar = a.part.ptr<std::uint8_t>(y);
    const std::uint8_t* cr = pr.judged_care.ptr<std::uint8_t>(y);
    const float* lt = learned.empty() ? nullptr : learned.ptr<float>(y);
    float* d = a.deviation.ptr<float>(y);
    std::uint8_t* def = judge ? a.defect.ptr<std::uint8_t>(y) : nullptr;
    for (int x = 0; x < t.cols; ++x) {
      const float v = ar[x];
      // In the template's gray levels (divided by the fitted gain), so one threshold holds
      // under dim and bright light alike.
      const float dev = cr[x] ? std::max({0.0f, v - (g * hi[x] + o), (g * lo[x] + o) - v}) * inv_gain : 0.0f;
      d[x] = dev;
      if (def) def[x] = dev > (lt ? std::max(thr, lt[x]) : thr) ? 255 : 0;
    }
  }
  return a;
}

cv::Rect image_box(const cv::Matx23d& fwd, const cv::Rect& r) {
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  // Pixel r spans [x - 0.5, x + w - 0.5] in template coordinates.
  const double xs[2] = {r.x - 0.5, r.x + r.width - 0.5}, ys[2] = {r.y - 0.5, r.y + r.height - 0.5};
  for (double x : xs)
    for (double y : ys) {
      const double u = fwd(0, 0) * x + fwd(0, 1) * y + fwd(0, 2), v = fwd(1, 0) * x + fwd(1, 1) * y + fwd(1, 2);
      x0 = std::min(x0, u), x1 = std::max(x1, u), y0 = std::min(y0, v), y1 = std::max(y1, v);
    }
  const int ix0 = static_cast<int>(std::floor(x0 + 0.5)), iy0 = static_cast<int>(std::floor(y0 + 0.5));
  const int ix1 = static_cast<int>(std::ceil(x1 + 0.5)), iy1 = static_cast<int>(std::ceil(y1 + 0.5));
  return {ix0, iy0, ix1 - ix0, iy1 - iy0};
}

// Box of the largest 8-connected group of set pixels (ties: the lowest label); empty when none.
// Labels, then one pass for areas and boxes: OpenCV's labelling with statistics costs ten times
// the labelling alone on a 100 px part.
cv::Rect largest_component_box(const cv::Mat& fg) {
  cv::Mat labels;
  const int n = cv::connectedComponents(fg, labels, 8, CV_32S);
  if (n <= 1) return {};
  std::vector<int> area(static_cast<std::size_t>(n), 0), x0(area.size(), fg.cols), y0(area.size(), fg.rows),
      x1(area.size(), -1), y1(area.size(), -1);
  // By runs of one label along each row: a part's rows are long runs, so few updates.
  for (int y = 0; y < labels.rows; ++y) {
    const int* r = labels.ptr<int>(y);
    for (int x = 0; x < labels.cols;) {
      const int label = r[x];
      int end = x + 1;
      while (end < labels.cols && r[end] == label) ++end;
      if (label != 0) {
        const auto i = static_cast<std::size_t>(label);
        area[i] += end - x;
        x0[i] = std::min(x0[i], x);
        x1[i] = std::max(x1[i], end - 1);
        y0[i] = std::min(y0[i], y);
        y1[i] = std::max(y1[i], y);
      }
      x = end;
    }
  }
  std::size_t best = 1;
  for (std::size_t i = 2; i < area.size(); ++i)
    if (area[i] > area[best]) best = i;
  return {x0[best], y0[best], x1[best] - x0[best] + 1, y1[best] - y0[best] + 1};
}

// Extent of the part along the template axes: the largest blob of the aligned image that differs
// from the background by more than a quarter of the part's contrast. The background level is read
// on the template's border, which a taught template keeps as background (or, where the care mask
// covers the border, the level the mask excludes). A global Otsu split is not used: a printed part
// (a can's dark label print) would be cut through the print, not at its outline.
// Median grey level of a histogram holding n > 0 pixels.
double histogram_median(const std::array<int, 256>& h, int n) {
  int seen = 0;
  for (int v = 0; v < 256; ++v)
    if ((seen += h[static_cast<std::size_t>(v)]) > n / 2) return v;
  return 255;
}

double median_at(const cv::Mat& img, const std::vector<cv::Point>& where) {
  std::array<int, 256> h{};
  for (const cv::Point& p : where) ++h[img.at<std::uint8_t>(p)];
  return histogram_median(h, static_cast<int>(where.size()));
}

double median_over(const cv::Mat& img, const cv::Mat& mask) {
  std::array<int, 256> h{};
  int n = 0;
  for (int y = 0; y < img.rows; ++y) {
    const std::uint8_t* r = img.ptr<std::uint8_t>(y);
    const std::uint8_t* m = mask.ptr<std::uint8_t>(y);
    for (int x = 0; x < img.cols; ++x)
      if (m[x]) ++h[r[x]], ++n;
  }
  return n > 0 ? histogram_median(h, n) : 0.0;
}

// The through-holes the aligned part covers (verify.hpp, "Through-holes").
void check_holes(const Verifier::Prepared& pr, const Aligned& a, const cv::Matx23d& fwd, Verification& out) {
  if (pr.holes.empty() || pr.belt_around.empty()) return;
  const double belt = median_at(a.part, pr.belt_around), part = median_over(a.part, pr.fit_care);
  if (std::abs(part - belt) < kMinHoleContrast) return;
  const double half = 0.5 * std::abs(part - belt);
  for (std::size_t i = 0; i < pr.holes.size(); ++i) {
    int covered = 0;
    for (const cv::Point& p : pr.holes[i]) covered += std::abs(a.part.at<std::uint8_t>(p) - belt) > half ? 1 : 0;
    const double share = static_cast<double>(covered) / static_cast<double>(pr.holes[i].size());
    if (share > pr.params.max_hole_covered) out.covered_holes.push_back({image_box(fwd, pr.hole_boxes[i]), share});
  }
}

void measure_size(const MatchModel& model, const Aligned& a, double scale, Verification& out) {
  const cv::Mat& mask = model.mask();
  const cv::Mat& part = a.part;
  if (part.rows < 5 || part.cols < 5) return;
  // Medians from histograms: no per-pixel storage. The border is the outer two rows and columns.
  // Near the frame's edge only what the frame shows counts (a.seen): the replicated edge would
  // otherwise be read as background or, where it repeats the part's rim, as part out to the box.
  std::array<int, 256> border{}, inside{};
  int n_border = 0, n_inside = 0;
  const bool all_seen = a.seen.empty();
  for (int y = 0; y < part.rows; ++y) {
    const std::uint8_t* pr = part.ptr<std::uint8_t>(y);
    const std::uint8_t* sr = all_seen ? nullptr : a.seen.ptr<std::uint8_t>(y);
    auto to_border = [&](int x) {
      const int c = !sr || sr[x] ? 1 : 0;
      border[pr[x]] += c;
      n_border += c;
    };
    if (y < 2 || y >= part.rows - 2) {
      for (int x = 0; x < part.cols; ++x) to_border(x);
      continue;
    }
    const int right = part.cols - 2;
    to_border(0), to_border(1), to_border(right), to_border(right + 1);
    const std::uint8_t* mr = mask.ptr<std::uint8_t>(y);
    for (int x = 2; x < right; ++x) {
      const int care = mr[x] && (!sr || sr[x]) ? 1 : 0;
      inside[pr[x]] += care;
      n_inside += care;
    }
  }
  if (n_inside == 0 || n_border == 0) return;
  const double background = histogram_median(border, n_border);
  const double level = histogram_median(inside, n_inside);
  const double step = std::max(8.0, 0.25 * std::abs(level - background));
  // |A - background| > step by table: one lookup a pixel.
  std::array<std::uint8_t, 256> differs{};
  for (int v = 0; v < 256; ++v) differs[static_cast<std::size_t>(v)] = std::abs(v - background) > step ? 255 : 0;
  cv::Mat fg(part.size(), CV_8UC1);
  for (int y = 0; y < part.rows; ++y) {
    const std::uint8_t* pr = part.ptr<std::uint8_t>(y);
    std::uint8_t* fr = fg.ptr<std::uint8_t>(y);
    for (int x = 0; x < part.cols; ++x) fr[x] = differs[pr[x]];
  }
  if (!all_seen) cv::bitwise_and(fg, a.seen, fg);
  cv::morphologyEx(fg, fg, cv::MORPH_CLOSE, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(5, 5)));
  const cv::Rect box = largest_component_box(fg);
  if (box.empty()) return;
  out.size_along_px = box.width * scale;
  out.size_across_px = box.height * scale;
}

}  // namespace

Verifier::Verifier(const MatchModel& model, const VerifyParams& params) {
  if (model.empty()) throw std::invalid_argument("verify: empty model");
  if (!params.learned_tolerance.empty())
    CV_Assert(params.learned_tolerance.type() == CV_32F && params.learned_tolerance.size() == model.template_size());
  if (!params.judged_mask.empty())
    CV_Assert(params.judged_mask.type() == CV_8UC1 && params.judged_mask.size() == model.template_size());
  auto pr = std::make_shared<Prepared>();
  pr->model = model;
  pr->params = params;
  pr->fit_care = eroded(model.mask(), params.edge_margin_px);
  pr->judged_care = params.judged_mask.empty() ? pr->fit_care : eroded(params.judged_mask, params.edge_margin_px);
  cv::dilate(model.templ(), pr->tmax, cv::Mat(), cv::Point(-1, -1), 1, cv::BORDER_REPLICATE);
  cv::erode(model.templ(), pr->tmin, cv::Mat(), cv::Point(-1, -1), 1, cv::BORDER_REPLICATE);
  if (!params.belt_mask.empty()) {
    CV_Assert(params.belt_mask.type() == CV_8UC1 && params.belt_mask.size() == model.template_size());
    cv::findNonZero((params.belt_mask >= 64) & (params.belt_mask < 192), pr->belt_around);
    cv::Mat labels, stats, centroids;
    const int n = cv::connectedComponentsWithStats(params.belt_mask >= 192, labels, stats, centroids, 8, CV_32S);
    for (int i = 1; i < n; ++i) {
      pr->hole_boxes.emplace_back(stats.at<int>(i, cv::CC_STAT_LEFT), stats.at<int>(i, cv::CC_STAT_TOP),
                                  stats.at<int>(i, cv::CC_STAT_WIDTH), stats.at<int>(i, cv::CC_STAT_HEIGHT));
      pr->holes.emplace_back();
      cv::findNonZero(labels == i, pr->holes.back());
    }
  }
  prepared_ = std::move(pr);
}

Verification Verifier::verify(const cv::Mat& image8u, const Match& match) const {
  if (!prepared_) throw std::invalid_argument("verify: empty verifier");
  const MatchModel& model = prepared_->model;
  const VerifyParams& params = prepared_->params;
  const Aligned a = align(*prepared_, image8u, match, std::max(0.0, params.defect_threshold), params.learned_tolerance);
  Verification out;
  out.gain = a.gain;
  out.offset = a.offset;
  out.score = a.ncc;

  const cv::Mat& defect = a.defect;
  cv::Mat labels, stats, centroids;
  const int n = cv::countNonZero(defect) == 0 ? 1 : cv::connectedComponentsWithStats(defect, labels, stats, centroids, 8, CV_32S);
  const cv::Matx23d fwd = template_to_image(model, match);
  const double s2 = match.scale * match.scale;
  for (int i = 1; i < n; ++i) {
    const double area = stats.at<int>(i, cv::CC_STAT_AREA) * s2;
    if (area < params.min_defect_area_px) continue;
    DefectRegion r;
    r.area_px = area;
    const cv::Rect tb(stats.at<int>(i, cv::CC_STAT_LEFT), stats.at<int>(i, cv::CC_STAT_TOP),
                      stats.at<int>(i, cv::CC_STAT_WIDTH), stats.at<int>(i, cv::CC_STAT_HEIGHT));
    r.box_px = image_box(fwd, tb);
    double mx = 0;
    cv::minMaxLoc(a.deviation(tb), nullptr, &mx, nullptr, nullptr, labels(tb) == i);
    r.max_deviation = mx;
    const double cx = centroids.at<double>(i, 0), cy = centroids.at<double>(i, 1);
    r.centroid_px = {fwd(0, 0) * cx + fwd(0, 1) * cy + fwd(0, 2), fwd(1, 0) * cx + fwd(1, 1) * cy + fwd(1, 2)};
    out.defects.push_back(r);
  }
  std::sort(out.defects.begin(), out.defects.end(),
            [](const DefectRegion& x, const DefectRegion& y) { return x.area_px > y.area_px; });
  measure_size(model, a, match.scale, out);
  check_holes(*prepared_, a, fwd, out);
  return out;
}

Verification verify(const MatchModel& model, const cv::Mat& image8u, const Match& match, const VerifyParams& params) {
  return Verifier(model, params).verify(image8u, match);
}

cv::Mat learn_tolerance(const MatchModel& model, const std::vector<GoodSample>& samples, double safety, double margin) {
  if (samples.empty()) throw std::invalid_argument("learn_tolerance: no good samples");
  cv::Mat worst(model.template_size(), CV_32F, cv::Scalar(0));
  VerifyParams whole;
  whole.edge_margin_px = 0;
  const Verifier verifier(model, whole);
  for (const GoodSample& g : samples) {
    const Aligned a = align(verifier.prepared(), g.image8u, g.match);
    worst = cv::max(worst, a.deviation);
  }
  // A deviation seen at one pixel is allowed at its neighbours: the next part's sub-pixel phase
  // moves edges by up to a pixel.
  cv::dilate(worst, worst, cv::Mat());
  return worst * safety + margin;
}

cv::Mat with_small_holes_filled(const cv::Mat& care, double max_hole_px) {
  CV_Assert(care.type() == CV_8UC1);
  cv::Mat out = care.clone();
  cv::Mat holes = care == 0, labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(holes, labels, stats, centroids, 8, CV_32S);
  for (int i = 1; i < n; ++i) {
    const int x = stats.at<int>(i, cv::CC_STAT_LEFT), y = stats.at<int>(i, cv::CC_STAT_TOP);
    const int w = stats.at<int>(i, cv::CC_STAT_WIDTH), h = stats.at<int>(i, cv::CC_STAT_HEIGHT);
    const bool enclosed = x > 0 && y > 0 && x + w < care.cols && y + h < care.rows;
    if (enclosed && stats.at<int>(i, cv::CC_STAT_AREA) <= max_hole_px) out.setTo(255, labels == i);
  }
  return out;
}

}  // namespace cell::vision
