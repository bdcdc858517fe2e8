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

void screen_scalar(const QuadTemplate& t, const std::uint32_t* qr, std::size_t stride, int y0, int nx,
                   std::int32_t* out, std::size_t ostride) {
  const int nx16 = (nx + 15) / 16 * 16;
  for (int r = 0; r < 4; ++r) {
    std::int32_t* o = out + static_cast<std::size_t>(r) * ostride;
    for (int x = 0; x < nx16; ++x) o[x] = 0;
    for (std::size_t k = 0; k < t.taps.size(); ++k) {
      std::int32_t tap[4];
      for (int q = 0; q < 4; ++q) tap[q] = static_cast<std::int8_t>(static_cast<std::uint32_t>(t.taps[k]) >> (8 * q));
      const std::uint32_t* row = qr + static_cast<std::size_t>(y0 + r + t.dy[k]) * stride + t.dx[k];
      for (int x = 0; x < nx16; ++x) {
        std::int32_t v = 0;
        for (int q = 0; q < 4; ++q) v += tap[q] * static_cast<std::int32_t>((row[x] >> (8 * q)) & 0xffu);
        o[x] += v;
      }
    }
  }
}

void update_best_scalar(const std::int32_t* num, const float* inv, float scale, int n, float* best, int* pose, int p) {
  for (int x = 0; x < n; ++x) {
    const float v = static_cast<float>(num[x]) * scale * inv[x];
    if (v > best[x]) {
      best[x] = v;
      pose[x] = p;
    }
  }
}

void care_inv_sd_scalar(const CareRows& runs, const std::int32_t* pre1, const std::int32_t* pre2, std::size_t pw,
                        int y, int x0, int n, float* inv) {
  care_inv_sd_scalar_from(runs, pre1, pre2, pw, y, x0, 0, n, inv);
}

}  // namespace

void care_inv_sd_scalar_from(const CareRows& runs, const std::int32_t* pre1, const std::int32_t* pre2, std::size_t pw,
                             int y, int x0, int begin, int n, float* inv) {
  for (int i = begin; i < n; ++i) {
    std::int64_t s1 = 0, s2 = 0;
    for (std::size_t k = 0; k < runs.count; ++k) {
      const CareRun& r = runs.runs[k];
      const std::size_t o = static_cast<std::size_t>(y + r.dy) * pw + static_cast<std::size_t>(x0 + i + r.dx);
      s1 += pre1[o + static_cast<std::size_t>(r.len)] - pre1[o];
      s2 += pre2[o + static_cast<std::size_t>(r.len)] - pre2[o];
    }
    inv[i] = inv_sd_of(static_cast<double>(s1), static_cast<double>(s2), static_cast<double>(runs.care));
  }
}

void pyr_row_h_scalar(const std::uint8_t* s, int w, std::uint16_t* o, int dw) {
  for (int x = 0; x < dw; ++x) {
    const int c = 2 * x;
    o[x] = static_cast<std::uint16_t>(s[reflect101(c - 2, w)] + 4 * s[reflect101(c - 1, w)] + 6 * s[reflect101(c, w)] +
                                      4 * s[reflect101(c + 1, w)] + s[reflect101(c + 2, w)]);
  }
}

void pyr_row_v_scalar(const std::uint16_t* const r[5], int dw, std::uint8_t* o) {
  for (int x = 0; x < dw; ++x)
    o[x] = static_cast<std::uint8_t>((r[0][x] + 4 * r[1][x] + 6 * r[2][x] + 4 * r[3][x] + r[4][x] + 128) >> 8);
}

void refine_sums_scalar_from(const RefinePoints& p, std::size_t begin, const float w[6], const std::uint8_t* img,
                             std::size_t stride, RefineSums& out) {
  for (std::size_t i = begin; i < p.n; ++i) {
    const float x = w[0] * p.px[i] + w[1] * p.py[i] + w[2];
    const float y = w[3] * p.px[i] + w[4] * p.py[i] + w[5];
    const int ix = static_cast<int>(x), iy = static_cast<int>(y);
    const float fx = x - static_cast<float>(ix), fy = y - static_cast<float>(iy);
    const std::uint8_t* r0 = img + static_cast<std::size_t>(iy) * stride + static_cast<std::size_t>(ix);
    const std::uint8_t* r1 = r0 + stride;
    const float top = r0[0] + fx * static_cast<float>(r0[1] - r0[0]);
    const float bottom = r1[0] + fx * static_cast<float>(r1[1] - r1[0]);
    const double v = top + fy * (bottom - top) - 128.0f;
    out.v += v;
    out.vv += v * v;
    out.vt += v * p.t[i];
    for (int k = 0; k < p.np; ++k) out.vsd[k] += v * p.sd[k][i];
  }
}

void warp_bilinear_scalar_rows(const cv::Mat& img8u, const float w[6], cv::Mat& out8u, int y0, int y1, int x0) {
  const float max_x = static_cast<float>(img8u.cols - 1), max_y = static_cast<float>(img8u.rows - 1);
  const int last_x = std::max(0, img8u.cols - 2), last_y = std::max(0, img8u.rows - 2);
  const std::size_t step = img8u.step[0];
  const bool wide = img8u.cols > 1, tall = img8u.rows > 1;
  for (int y = y0; y < y1; ++y) {
    std::uint8_t* o = out8u.ptr<std::uint8_t>(y);
    const float fy_ = static_cast<float>(y);
    for (int x = x0; x < out8u.cols; ++x) {
      const float fx_ = static_cast<float>(x);
      const float sx = std::clamp(w[0] * fx_ + w[1] * fy_ + w[2], 0.0f, max_x);
      const float sy = std::clamp(w[3] * fx_ + w[4] * fy_ + w[5], 0.0f, max_y);
      const int ix = std::min(static_cast<int>(sx), last_x), iy = std::min(static_cast<int>(sy), last_y);
      const float ax = sx - static_cast<float>(ix), ay = sy - static_cast<float>(iy);
      const std::uint8_t* r0 = img8u.ptr<std::uint8_t>(iy) + ix;
      const std::uint8_t* r1 = tall ? r0 + step : r0;
      const float p01 = wide ? r0[1] : r0[0], p11 = wide ? r1[1] : r1[0];
      const float top = r0[0] + ax * (p01 - r0[0]);
      const float bottom = r1[0] + ax * (p11 - r1[0]);
      o[x] = static_cast<std::uint8_t>(top + ay * (bottom - top) + 0.5f);
    }
  }
}

namespace {

void warp_bilinear_scalar(const cv::Mat& img8u, const float w[6], cv::Mat& out8u) {
  warp_bilinear_scalar_rows(img8u, w, out8u, 0, out8u.rows, 0);
}

void refine_sums_scalar(const RefinePoints& p, const float w[6], const std::uint8_t* img, std::size_t stride,
                        RefineSums& out) {
  refine_sums_scalar_from(p, 0, w, img, stride, out);
}

const Kernels kScalar{&sums_scalar, &ti_scalar, &sad_scalar, &screen_scalar, &update_best_scalar,
                      &care_inv_sd_scalar, &pyr_row_h_scalar, &pyr_row_v_scalar, &refine_sums_scalar, &warp_bilinear_scalar, "scalar"};

// Appends the spans of one box row; runs are padded with don't-care pixels to a multiple of 8
// (inside the box) so the vector kernels rarely need a scalar tail.
void add_row_spans(int row, const std::uint8_t* care, const std::uint8_t* val, int box_w, SpanTemplate& out) {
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

// The smallest box [x0, x1] x [y0, y1] holding every care flag of a w x h grid (one pixel if none).
void care_box(const std::vector<std::uint8_t>& care, int w, int h, int& x0, int& y0, int& x1, int& y1) {
  x0 = w, y0 = h, x1 = -1, y1 = -1;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (care[static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x)]) {
        x0 = std::min(x0, x), x1 = std::max(x1, x);
        y0 = std::min(y0, y), y1 = std::max(y1, y);
      }
  if (x1 < 0) x0 = y0 = x1 = y1 = 0;
}

}  // namespace

const Kernels& scalar_kernels() { return kScalar; }

namespace {
const Kernels* g_override = nullptr;
}

const Kernels& best_kernels() {
  static const Kernels* const chosen =
      avx2_vnni_kernels() ? avx2_vnni_kernels() : (avx2_kernels() ? avx2_kernels() : &kScalar);
  return g_override ? *g_override : *chosen;
}

void override_best_kernels(const Kernels* k) { g_override = k; }

void build_quad_rows(const cv::Mat& img, std::vector<std::uint32_t>& qr, std::size_t& stride) {
  CV_Assert(img.type() == CV_8UC1);
  stride = static_cast<std::size_t>(img.cols) + 16;
  qr.assign(stride * static_cast<std::size_t>(img.rows + 4), 0);
  for (int y = 0; y < img.rows; ++y) {
    const std::uint8_t* r = img.ptr<std::uint8_t>(y);
    std::uint32_t* o = qr.data() + static_cast<std::size_t>(y) * stride;
    const int n = img.cols;
    for (int x = 0; x < n; ++x) {
      std::uint32_t v = 0;
      for (int q = 0; q < 4 && x + q < n; ++q) v |= static_cast<std::uint32_t>(r[x + q]) << (8 * q);
      o[x] = v;
    }
  }
}

void make_span_template(const cv::Mat& templ, const cv::Mat& mask, double angle_deg, double scale,
                        SpanTemplate& out, bool trim) {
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
  out.turned_w = out.box_w;
  out.turned_h = out.box_h;
  out.angle_deg = angle_deg;
  out.scale = scale;
  out.spans.clear();
  out.t.clear();
  out.m.clear();

  // Template and mask padded by one don't-care pixel, so the four bilinear neighbours of any point
  // within a pixel of the template are addressable without bounds checks.
  const int pw = w + 2, ph = h + 2;
  std::vector<std::uint8_t>& pt = out.pad_t;
  std::vector<std::uint8_t>& pm = out.pad_m;
  pt.assign(static_cast<std::size_t>(pw) * static_cast<std::size_t>(ph), 0);
  pm.assign(pt.size(), 0);
  for (int y = 0; y < h; ++y) {
    const std::uint8_t* tr = templ.ptr<std::uint8_t>(y);
    const std::uint8_t* mr = mask.empty() ? nullptr : mask.ptr<std::uint8_t>(y);
    const std::size_t o = static_cast<std::size_t>(y + 1) * static_cast<std::size_t>(pw) + 1;
    for (int x = 0; x < w; ++x) {
      pt[o + static_cast<std::size_t>(x)] = tr[x];
      pm[o + static_cast<std::size_t>(x)] = (!mr || mr[x]) ? 1 : 0;
    }
  }
  // The care flags and values of every box row, then the spans (of the care pixels' box, if trimmed).
  const std::size_t bw = static_cast<std::size_t>(out.box_w);
  out.row_care.assign(bw * static_cast<std::size_t>(out.box_h), 0);
  out.row_val.assign(out.row_care.size(), 0);
  // Along a box row the template coordinates move linearly: t = t0 + j * dt. At multiples of 90
  // degrees and scale 1 every term is a small integer or half, so those poses sample exactly.
  const double dtx = c / scale, dty = s / scale;
  auto clip = [](double t0, double dt, double hi, double& jlo, double& jhi) {
    // j range with 0 <= t0 + j dt <= hi
    if (dt == 0) {
      if (t0 < 0 || t0 > hi) jlo = 1, jhi = 0;
      return;
    }
    double a = -t0 / dt, b = (hi - t0) / dt;
    if (a > b) std::swap(a, b);
    jlo = std::max(jlo, a);
    jhi = std::min(jhi, b);
  };
  for (int i = 0; i < out.box_h; ++i) {
    const double qy = i - out.cy;
    const double tx0 = ctx + (c * -out.cx - s * qy) / scale;
    const double ty0 = cty + (s * -out.cx + c * qy) / scale;
    std::uint8_t* care = out.row_care.data() + static_cast<std::size_t>(i) * bw;
    std::uint8_t* val = out.row_val.data() + static_cast<std::size_t>(i) * bw;
    double jlo = 0, jhi = out.box_w - 1;
    clip(tx0, dtx, w - 1, jlo, jhi);
    clip(ty0, dty, h - 1, jlo, jhi);
    const int j0 = std::max(0, static_cast<int>(std::ceil(jlo - 1e-9)));
    const int j1 = std::min(out.box_w - 1, static_cast<int>(std::floor(jhi + 1e-9)));
    for (int j = j0; j <= j1; ++j) {
      const double tx = tx0 + j * dtx, ty = ty0 + j * dty;
      if (tx < 0 || ty < 0 || tx > w - 1 || ty > h - 1) continue;
      const int x0 = static_cast<int>(tx), y0 = static_cast<int>(ty);  // tx, ty >= 0: truncation floors
      const double ax = tx - x0, ay = ty - y0;
      const std::size_t idx = static_cast<std::size_t>(y0 + 1) * static_cast<std::size_t>(pw) + static_cast<std::size_t>(x0 + 1);
      const bool nx = ax > 0, ny = ay > 0;
      // Every neighbour with a non-zero weight must care.
      if (!pm[idx] || (nx && !pm[idx + 1]) || (ny && !pm[idx + static_cast<std::size_t>(pw)]) ||
          (nx && ny && !pm[idx + static_cast<std::size_t>(pw) + 1]))
        continue;
      const double v = (1 - ax) * (1 - ay) * pt[idx] + ax * (1 - ay) * pt[idx + 1] +
                       (1 - ax) * ay * pt[idx + static_cast<std::size_t>(pw)] + ax * ay * pt[idx + static_cast<std::size_t>(pw) + 1];
      care[j] = 1;
      val[j] = static_cast<std::uint8_t>(std::min(255.0, v + 0.5));
    }
  }
  int x0 = 0, y0 = 0, x1 = out.box_w - 1, y1 = out.box_h - 1;
  if (trim) care_box(out.row_care, out.box_w, out.box_h, x0, y0, x1, y1);
  for (int i = y0; i <= y1; ++i) {
    const std::size_t o = static_cast<std::size_t>(i) * bw + static_cast<std::size_t>(x0);
    add_row_spans(i - y0, out.row_care.data() + o, out.row_val.data() + o, x1 - x0 + 1, out);
  }
  out.box_w = x1 - x0 + 1;
  out.box_h = y1 - y0 + 1;
  out.cx -= x0;
  out.cy -= y0;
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

void make_quad_template(const SpanTemplate& pose, cv::Size ts, QuadTemplate& out, int keep_every) {
  out.taps.clear();
  out.dy.clear();
  out.dx.clear();
  // The care pixels screened: those of every keep_every-th quad of a row, staggered by row so the
  // kept quads spread evenly over the footprint.
  std::vector<std::uint8_t> used(pose.t.size(), 0);
  int row = -1, quad_in_row = 0;
  for (const Span& sp : pose.spans) {
    if (sp.dy != row) row = sp.dy, quad_in_row = 0;
    for (int j = 0; j < sp.len; j += 4, ++quad_in_row) {
      if ((quad_in_row + row) % keep_every != 0) continue;
      for (int q = 0; q < 4 && j + q < sp.len; ++q) {
        const std::size_t i = static_cast<std::size_t>(sp.off + j + q);
        used[i] = pose.m[i] ? 1 : 0;
      }
    }
  }
  std::int64_t n = 0, sum = 0;
  for (std::size_t i = 0; i < used.size(); ++i)
    if (used[i]) ++n, sum += pose.t[i];
  const double mean = n ? static_cast<double>(sum) / static_cast<double>(n) : 0.0;
  // Taps k * (T - mean), the largest deviation scaled to kMaxScreenTap - 1 so a low-contrast top
  // level keeps its precision; the zero-sum nudge below moves a tap by at most 1.
  double dev = 0;
  for (std::size_t i = 0; i < pose.t.size(); ++i)
    if (used[i]) dev = std::max(dev, std::abs(pose.t[i] - mean));
  const double k = dev > 0 ? (kMaxScreenTap - 1) / dev : 0.0;
  // Rounded taps, then nudged so they sum to exactly zero: otherwise the residual times the
  // window's mean grey level leaks into the correlation, which dominates on flat windows.
  std::vector<double> exact;
  std::vector<int> tap;
  for (std::size_t i = 0; i < pose.t.size(); ++i) {
    const double e = used[i] ? k * (pose.t[i] - mean) : 0.0;
    exact.push_back(e);
    tap.push_back(static_cast<int>(std::lround(e)));
  }
  long residual = 0;
  for (int v : tap) residual += v;
  while (residual != 0) {
    // The care pixel whose rounding moved furthest in the residual's direction gives one back.
    std::size_t best = 0;
    double worst = -1e300;
    for (std::size_t i = 0; i < tap.size(); ++i) {
      if (!used[i]) continue;
      const double err = (tap[i] - exact[i]) * (residual > 0 ? 1.0 : -1.0);
      if (err > worst) worst = err, best = i;
    }
    tap[best] += residual > 0 ? -1 : 1;
    residual += residual > 0 ? -1 : 1;
  }
  double norm = 0;
  for (const Span& sp : pose.spans) {
    for (int j = 0; j < sp.len; j += 4) {
      std::uint32_t packed = 0;
      for (int q = 0; q < 4 && j + q < sp.len; ++q) {
        const int v = tap[static_cast<std::size_t>(sp.off + j + q)];
        CV_DbgAssert(std::abs(v) <= kMaxScreenTap);
        norm += static_cast<double>(v) * v;
        packed |= (static_cast<std::uint32_t>(v) & 0xffu) << (8 * q);
      }
      if (packed == 0) continue;
      out.taps.push_back(static_cast<std::int32_t>(packed));
      out.dy.push_back(static_cast<std::int16_t>(sp.dy));
      out.dx.push_back(static_cast<std::int16_t>(sp.dx + j));
    }
  }
  out.care = n;
  out.inv_norm = norm > 0 ? 1.0 / std::sqrt(norm * static_cast<double>(n)) : 0.0;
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

void pyr_down(const cv::Mat& src, cv::Mat& dst, std::vector<std::uint16_t>& scratch) {
  CV_Assert(src.type() == CV_8UC1 && src.cols >= 2 && src.rows >= 2);
  const int w = src.cols, h = src.rows, dw = (w + 1) / 2, dh = (h + 1) / 2;
  dst.create(dh, dw, CV_8UC1);
  const Kernels& k = best_kernels();
  scratch.resize(static_cast<std::size_t>(h) * static_cast<std::size_t>(dw));
  for (int y = 0; y < h; ++y)
    k.pyr_row_h(src.ptr<std::uint8_t>(y), w, scratch.data() + static_cast<std::size_t>(y) * static_cast<std::size_t>(dw), dw);
  for (int y = 0; y < dh; ++y) {
    const std::uint16_t* r[5];
    for (int j = 0; j < 5; ++j)
      r[j] = scratch.data() + static_cast<std::size_t>(reflect101(2 * y - 2 + j, h)) * static_cast<std::size_t>(dw);
    k.pyr_row_v(r, dw, dst.ptr<std::uint8_t>(y));
  }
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
