// Scalar score kernels (the reference the AVX2 ones must equal), span templates and the score
// formulas shared by score maps, search and verification.
#include <algorithm>
#include <cmath>
#include <numbers>

#include "kernels.hpp"

namespace cell::vision::detail {
namespace {

void sums_scalar(const SpanTemplate& t, const std::uint8_t* img, std::size_t stride, Sums& out) {
  std::int64_t ti = 0, si = 0, sii = 0;
  for (const Span& sp : t.spans) {
    const std::uint8_t* p = img + static_cast<std::size_t>(sp.dy) * stride + sp.dx;
    const std::uint8_t* tp = t.t.data() + sp.off;
    const std::uint8_t* mp = t.m.data() + sp.off;
    std::int32_t rti = 0, rsi = 0, rsii = 0;  // a row is at most a few thousand px: no overflow
    for (int k = 0; k < sp.len; ++k) {
      const std::int32_t v = p[k];
      const std::int32_t vm = mp[k] ? v : 0;
      rti += v * tp[k];
      rsi += vm;
      rsii += vm * v;
    }
    ti += rti;
    si += rsi;
    sii += rsii;
  }
  out = Sums{ti, si, sii};
}

std::int64_t ti_scalar(const SpanTemplate& t, const std::uint8_t* img, std::size_t stride) {
  std::int64_t ti = 0;
  for (const Span& sp : t.spans) {
    const std::uint8_t* p = img + static_cast<std::size_t>(sp.dy) * stride + sp.dx;
    const std::uint8_t* tp = t.t.data() + sp.off;
    std::int32_t r = 0;
    for (int k = 0; k < sp.len; ++k) r += p[k] * tp[k];
    ti += r;
  }
  return ti;
}

std::int64_t sad_scalar(const SpanTemplate& t, const std::uint8_t* img, std::size_t stride) {
  std::int64_t sad = 0;
  for (const Span& sp : t.spans) {
    const std::uint8_t* p = img + static_cast<std::size_t>(sp.dy) * stride + sp.dx;
    const std::uint8_t* tp = t.t.data() + sp.off;
    const std::uint8_t* mp = t.m.data() + sp.off;
    std::int32_t r = 0;
    for (int k = 0; k < sp.len; ++k) r += mp[k] ? std::abs(p[k] - tp[k]) : 0;
    sad += r;
  }
  return sad;
}

void screen_scalar(const PairTemplate& t, const std::int32_t* pr, std::size_t stride, int y0, int nx,
                   std::int32_t* out, std::size_t ostride) {
  const int nx16 = (nx + 15) / 16 * 16;
  for (int r = 0; r < 4; ++r) {
    std::int32_t* o = out + static_cast<std::size_t>(r) * ostride;
    for (int x = 0; x < nx16; ++x) o[x] = 0;
    for (std::size_t k = 0; k < t.taps.size(); ++k) {
      const std::int32_t a = static_cast<std::int16_t>(t.taps[k] & 0xffff), b = t.taps[k] >> 16;
      const std::int32_t* row = pr + static_cast<std::size_t>(y0 + r + t.dy[k]) * stride + t.dx[k];
      for (int x = 0; x < nx16; ++x) o[x] += a * (row[x] & 0xffff) + b * (row[x] >> 16);
    }
  }
}

const Kernels kScalar{&sums_scalar, &ti_scalar, &sad_scalar, &screen_scalar, "scalar"};

// Appends the spans of one box row; runs are padded with don't-care pixels to a multiple of 8
// (inside the box) so the vector kernels rarely need a scalar tail.
void add_row_spans(int row, const std::vector<std::uint8_t>& care, const std::vector<std::uint8_t>& val,
                   int box_w, SpanTemplate& out) {
  int x = 0, prev_end = 0;  // padding never reaches back into the previous span
  while (x < box_w) {
    while (x < box_w && !care[static_cast<std::size_t>(x)]) ++x;
    if (x >= box_w) break;
    int end = x;
    while (end < box_w && care[static_cast<std::size_t>(end)]) ++end;
    int len = end - x;
    int pad = (8 - len % 8) % 8;
    int right = std::min(pad, box_w - end);
    int left = std::min(pad - right, x - prev_end);
    int start = x - left;
    len += left + right;
    // A padded run may swallow the start of the next run: merge by continuing from its end.
    int stop = start + len;
    while (stop < box_w && care[static_cast<std::size_t>(stop)]) ++stop;
    len = stop - start;
    out.spans.push_back(Span{row, start, len, static_cast<int>(out.t.size())});
    for (int k = start; k < stop; ++k) {
      const bool c = care[static_cast<std::size_t>(k)] != 0;
      out.t.push_back(c ? val[static_cast<std::size_t>(k)] : 0);
      out.m.push_back(c ? 255 : 0);
    }
    x = stop;
    prev_end = stop;
  }
}

}  // namespace

const Kernels& scalar_kernels() { return kScalar; }

const Kernels& best_kernels() {
  static const Kernels* const chosen = avx2_kernels() ? avx2_kernels() : &kScalar;
  return *chosen;
}

void make_span_template(const cv::Mat& templ, const cv::Mat& mask, double angle_deg, double scale,
                        SpanTemplate& out) {
  CV_Assert(templ.type() == CV_8UC1 && (mask.empty() || (mask.type() == CV_8UC1 && mask.size() == templ.size())));
  const int w = templ.cols, h = templ.rows;
  const double ctx = (w - 1) / 2.0, cty = (h - 1) / 2.0;
  const double rad = angle_deg * std::numbers::pi / 180.0;
  double c = std::cos(rad), s = std::sin(rad);
  // Exact multiples of 90 degrees must sample the template exactly.
  if (std::abs(c) < 1e-12) c = 0;
  if (std::abs(s) < 1e-12) s = 0;
  const double hx = scale * (std::abs(c) * ctx + std::abs(s) * cty);
  const double hy = scale * (std::abs(s) * ctx + std::abs(c) * cty);
  const double fx = ctx - std::floor(ctx), fy = cty - std::floor(cty);
  out.cx = fx + std::ceil(hx - fx - 1e-9);
  out.cy = fy + std::ceil(hy - fy - 1e-9);
  out.box_w = static_cast<int>(std::floor(out.cx + hx + 1e-9)) + 1;
  out.box_h = static_cast<int>(std::floor(out.cy + hy + 1e-9)) + 1;
  out.angle_deg = angle_deg;
  out.scale = scale;
  out.spans.clear();
  out.t.clear();
  out.m.clear();

  std::vector<std::uint8_t>& care = out.row_care;
  std::vector<std::uint8_t>& val = out.row_val;
  care.assign(static_cast<std::size_t>(out.box_w), 0);
  val.assign(static_cast<std::size_t>(out.box_w), 0);
  auto care_at = [&](int x, int y) {
    return x >= 0 && y >= 0 && x < w && y < h && (mask.empty() || mask.at<std::uint8_t>(y, x) != 0);
  };
  for (int i = 0; i < out.box_h; ++i) {
    const double qy = i - out.cy;
    for (int j = 0; j < out.box_w; ++j) {
      const double qx = j - out.cx;
      // Box offset q = R v * scale, R = [c s; -s c] (cv::getRotationMatrix2D); v = R^T q / scale.
      const double tx = ctx + (c * qx - s * qy) / scale;
      const double ty = cty + (s * qx + c * qy) / scale;
      const double x0f = std::floor(tx + 1e-9), y0f = std::floor(ty + 1e-9);
      const double ax = std::max(0.0, tx - x0f), ay = std::max(0.0, ty - y0f);
      const int x0 = static_cast<int>(x0f), y0 = static_cast<int>(y0f);
      const bool nx = ax > 1e-9, ny = ay > 1e-9;
      bool ok = care_at(x0, y0) && (!nx || care_at(x0 + 1, y0)) && (!ny || care_at(x0, y0 + 1)) &&
                (!nx || !ny || care_at(x0 + 1, y0 + 1));
      care[static_cast<std::size_t>(j)] = ok ? 1 : 0;
      if (!ok) continue;
      auto px = [&](int x, int y) { return static_cast<double>(templ.at<std::uint8_t>(y, x)); };
      double v = (1 - ax) * (1 - ay) * px(x0, y0);
      if (nx) v += ax * (1 - ay) * px(x0 + 1, y0);
      if (ny) v += (1 - ax) * ay * px(x0, y0 + 1);
      if (nx && ny) v += ax * ay * px(x0 + 1, y0 + 1);
      val[static_cast<std::size_t>(j)] = static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L));
    }
    add_row_spans(i, care, val, out.box_w, out);
  }
  std::int64_t n = 0, st = 0, stt = 0;
  for (std::size_t k = 0; k < out.t.size(); ++k) {
    if (!out.m[k]) continue;
    ++n;
    st += out.t[k];
    stt += out.t[k] * out.t[k];
  }
  out.n = n;
  out.st = st;
  out.stt = stt;
  const double mean = n ? static_cast<double>(st) / static_cast<double>(n) : 0.0;
  double ad = 0;
  for (std::size_t k = 0; k < out.t.size(); ++k)
    if (out.m[k]) ad += std::abs(out.t[k] - mean);
  out.abs_dev = ad;
  out.full_box = n == static_cast<std::int64_t>(out.box_w) * out.box_h;
}

void make_pair_template(const SpanTemplate& pose, cv::Size ts, PairTemplate& out) {
  out.taps.clear();
  out.dy.clear();
  out.dx.clear();
  const double mean = pose.n ? static_cast<double>(pose.st) / static_cast<double>(pose.n) : 0.0;
  double norm = 0;
  for (const Span& sp : pose.spans) {
    for (int k = 0; k < sp.len; k += 2) {
      std::int32_t v[2] = {0, 0};
      for (int j = 0; j < 2 && k + j < sp.len; ++j) {
        const std::size_t i = static_cast<std::size_t>(sp.off + k + j);
        if (!pose.m[i]) continue;
        v[j] = static_cast<std::int32_t>(std::lround(2.0 * (pose.t[i] - mean)));
        norm += static_cast<double>(v[j]) * v[j];
      }
      if (v[0] == 0 && v[1] == 0) continue;
      out.taps.push_back(static_cast<std::int32_t>((static_cast<std::uint32_t>(v[0]) & 0xffffu) |
                                                   (static_cast<std::uint32_t>(v[1]) << 16)));
      out.dy.push_back(static_cast<std::int16_t>(sp.dy));
      out.dx.push_back(static_cast<std::int16_t>(sp.dx + k));
    }
  }
  out.inv_norm = norm > 0 ? 1.0 / std::sqrt(norm * static_cast<double>(pose.n)) : 0.0;
  // Window: the template's own box (scaled), turned by 90 degrees when the pose is nearer to that.
  const double rad = pose.angle_deg * std::numbers::pi / 180.0;
  const bool turned = std::abs(std::sin(rad)) > std::abs(std::cos(rad));
  const int w = std::max(1, static_cast<int>(std::lround((turned ? ts.height : ts.width) * pose.scale)));
  const int h = std::max(1, static_cast<int>(std::lround((turned ? ts.width : ts.height) * pose.scale)));
  out.win_w = std::min(w, pose.box_w);
  out.win_h = std::min(h, pose.box_h);
  out.win_x = std::clamp(static_cast<int>(std::lround(pose.cx - (out.win_w - 1) / 2.0)), 0, pose.box_w - out.win_w);
  out.win_y = std::clamp(static_cast<int>(std::lround(pose.cy - (out.win_h - 1) / 2.0)), 0, pose.box_h - out.win_h);
}

double raw_score(ScoreMethod method, const SpanTemplate& t, const Sums& s, std::int64_t sad) {
  switch (method) {
    case ScoreMethod::l1:
      return static_cast<double>(sad);
    case ScoreMethod::l2:
      return static_cast<double>(s.ii - 2 * s.ti + t.stt);
    case ScoreMethod::ncc: {
      // All terms are exact integers; only the final division rounds.
      const std::int64_t num = t.n * s.ti - t.st * s.i;
      const std::int64_t vi = t.n * s.ii - s.i * s.i;
      const std::int64_t vt = t.n * t.stt - t.st * t.st;
      if (vi <= 0 || vt <= 0) return 0.0;  // flat window or flat template: no correlation
      const double r = static_cast<double>(num) / std::sqrt(static_cast<double>(vi) * static_cast<double>(vt));
      return std::clamp(r, -1.0, 1.0);
    }
  }
  return 0.0;
}

double similarity(ScoreMethod method, const SpanTemplate& t, const Sums& s, std::int64_t sad) {
  const double n = static_cast<double>(t.n);
  switch (method) {
    case ScoreMethod::l1: {
      const double at = std::max(t.abs_dev, n);
      const double q = static_cast<double>(sad) / at;
      return std::clamp(1.0 - q * q / 2.0, 0.0, 1.0);
    }
    case ScoreMethod::l2: {
      const double st = static_cast<double>(t.st);
      const double vt = std::max(static_cast<double>(t.stt) - st * st / n, n);
      return std::clamp(1.0 - raw_score(method, t, s, sad) / (2.0 * vt), 0.0, 1.0);
    }
    case ScoreMethod::ncc:
      return raw_score(method, t, s, sad);
  }
  return 0.0;
}

}  // namespace cell::vision::detail
