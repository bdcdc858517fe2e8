// Golden-template verification (see verify.hpp for the per-pixel rule).
#include "cell/vision/verify.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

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
  cv::Mat part;       // CV_32F, the image resampled into the template frame
  cv::Mat care;       // CV_8U, eroded care mask
  cv::Mat deviation;  // CV_32F, edge-fair deviation, 0 outside care
  double gain = 1, offset = 0, ncc = 0;
};

Aligned align(const MatchModel& model, const cv::Mat& image8u, const Match& m, int edge_margin_px) {
  if (model.empty()) throw std::invalid_argument("verify: empty model");
  CV_Assert(image8u.type() == CV_8UC1);
  Aligned a;
  const cv::Matx23d fwd = template_to_image(model, m);
  cv::Mat part8;
  cv::warpAffine(image8u, part8, cv::Mat(fwd), model.template_size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                 cv::BORDER_REPLICATE);
  part8.convertTo(a.part, CV_32F);
  // Into a new buffer: the model's mask is shared and must stay untouched.
  if (edge_margin_px > 0)
    cv::erode(model.mask(), a.care, cv::Mat(), cv::Point(-1, -1), edge_margin_px, cv::BORDER_CONSTANT, cv::Scalar(0));
  else
    a.care = model.mask().clone();

  // Least-squares gain/offset of the template onto the part over the care pixels.
  cv::Mat t;
  model.templ().convertTo(t, CV_32F);
  double n = 0, st = 0, sa = 0, stt = 0, sta = 0, saa = 0;
  for (int y = 0; y < t.rows; ++y) {
    const float* tr = t.ptr<float>(y);
    const float* ar = a.part.ptr<float>(y);
    const std::uint8_t* cr = a.care.ptr<std::uint8_t>(y);
    for (int x = 0; x < t.cols; ++x) {
      if (!cr[x]) continue;
      n += 1;
      st += tr[x];
      sa += ar[x];
      stt += static_cast<double>(tr[x]) * tr[x];
      sta += static_cast<double>(tr[x]) * ar[x];
      saa += static_cast<double>(ar[x]) * ar[x];
    }
  }
  const double vt = stt - st * st / std::max(n, 1.0), va = saa - sa * sa / std::max(n, 1.0);
  const double cov = sta - st * sa / std::max(n, 1.0);
  a.gain = vt > 0 ? cov / vt : 1.0;
  a.offset = n > 0 ? (sa - a.gain * st) / n : 0.0;
  a.ncc = vt > 0 && va > 0 ? cov / std::sqrt(vt * va) : 0.0;

  // Edge-fair deviation: distance from the part's value to the fitted template's 3x3 range.
  cv::Mat fitted = t * a.gain + a.offset, hi, lo;
  cv::dilate(fitted, hi, cv::Mat(), cv::Point(-1, -1), 1, cv::BORDER_REPLICATE);
  cv::erode(fitted, lo, cv::Mat(), cv::Point(-1, -1), 1, cv::BORDER_REPLICATE);
  cv::Mat above = a.part - hi, below = lo - a.part;
  a.deviation = cv::max(cv::max(above, below), 0.0);
  a.deviation.setTo(0, a.care == 0);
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

// Extent of the part along the template axes: the largest blob of the Otsu-thresholded aligned part
// whose polarity agrees with the care mask (or, for an all-care template, the blob under the centre).
void measure_size(const MatchModel& model, const Aligned& a, double scale, Verification& out) {
  cv::Mat part8;
  a.part.convertTo(part8, CV_8U);
  cv::Mat fg;
  cv::threshold(part8, fg, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
  const cv::Mat& mask = model.mask();
  const int care = cv::countNonZero(mask);
  bool invert = false;
  if (care < static_cast<int>(mask.total())) {
    cv::Mat inside = fg & mask;
    invert = 2 * cv::countNonZero(inside) < care;
  } else {
    invert = fg.at<std::uint8_t>(fg.rows / 2, fg.cols / 2) == 0;
  }
  if (invert) cv::bitwise_not(fg, fg);
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(fg, labels, stats, centroids, 8, CV_32S);
  int best = -1;
  for (int i = 1; i < n; ++i)
    if (best < 0 || stats.at<int>(i, cv::CC_STAT_AREA) > stats.at<int>(best, cv::CC_STAT_AREA)) best = i;
  if (best < 0) return;
  out.size_along_px = stats.at<int>(best, cv::CC_STAT_WIDTH) * scale;
  out.size_across_px = stats.at<int>(best, cv::CC_STAT_HEIGHT) * scale;
}

}  // namespace

Verification verify(const MatchModel& model, const cv::Mat& image8u, const Match& match, const VerifyParams& params) {
  const Aligned a = align(model, image8u, match, params.edge_margin_px);
  Verification out;
  out.gain = a.gain;
  out.offset = a.offset;
  out.score = a.ncc;

  cv::Mat tol(a.deviation.size(), CV_32F, cv::Scalar(params.defect_threshold));
  if (!params.learned_tolerance.empty()) {
    CV_Assert(params.learned_tolerance.type() == CV_32F && params.learned_tolerance.size() == tol.size());
    tol = cv::max(tol, params.learned_tolerance);
  }
  const cv::Mat defect = a.deviation > tol;
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(defect, labels, stats, centroids, 8, CV_32S);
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
  return out;
}

cv::Mat learn_tolerance(const MatchModel& model, const std::vector<GoodSample>& samples, double safety, double margin) {
  if (samples.empty()) throw std::invalid_argument("learn_tolerance: no good samples");
  cv::Mat worst(model.template_size(), CV_32F, cv::Scalar(0));
  for (const GoodSample& g : samples) {
    const Aligned a = align(model, g.image8u, g.match, 0);
    worst = cv::max(worst, a.deviation);
  }
  // A deviation seen at one pixel is allowed at its neighbours: the next part's sub-pixel phase
  // moves edges by up to a pixel.
  cv::dilate(worst, worst, cv::Mat());
  return worst * safety + margin;
}

}  // namespace cell::vision
