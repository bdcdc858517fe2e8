// Score maps equal a plain nested-loop reference (double accumulators) and cv::matchTemplate.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <random>

#include <opencv2/imgproc.hpp>

#include "cell/vision/match.hpp"
#include "kernels.hpp"

using namespace cell::vision;

namespace {

// Reference: the header's definitions, written the obvious way.
double ref_score(const cv::Mat& img, const cv::Mat& t, const cv::Mat& m, int x, int y, ScoreMethod method) {
  double n = 0, si = 0, st = 0;
  for (int v = 0; v < t.rows; ++v)
    for (int u = 0; u < t.cols; ++u) {
      if (!m.empty() && !m.at<uchar>(v, u)) continue;
      n += 1;
      si += img.at<uchar>(y + v, x + u);
      st += t.at<uchar>(v, u);
    }
  const double mi = si / n, mt = st / n;
  double l1 = 0, l2 = 0, cov = 0, vi = 0, vt = 0;
  for (int v = 0; v < t.rows; ++v)
    for (int u = 0; u < t.cols; ++u) {
      if (!m.empty() && !m.at<uchar>(v, u)) continue;
      const double a = img.at<uchar>(y + v, x + u), b = t.at<uchar>(v, u);
      l1 += std::abs(a - b);
      l2 += (a - b) * (a - b);
      cov += (a - mi) * (b - mt);
      vi += (a - mi) * (a - mi);
      vt += (b - mt) * (b - mt);
    }
  switch (method) {
    case ScoreMethod::l1: return l1;
    case ScoreMethod::l2: return l2;
    case ScoreMethod::ncc: return vi > 0 && vt > 0 ? cov / std::sqrt(vi * vt) : 0.0;
  }
  return 0;
}

cv::Mat random_image(std::mt19937& rng, int w, int h, bool smooth) {
  cv::Mat img(h, w, CV_8UC1);
  cv::randu(img, 0, 256);
  if (smooth) cv::GaussianBlur(img, img, cv::Size(0, 0), 1.5);
  (void)rng;
  return img;
}

cv::Mat random_mask(std::mt19937& rng, cv::Size s) {
  cv::Mat m(s, CV_8UC1, cv::Scalar(0));
  cv::ellipse(m, cv::Point(s.width / 2, s.height / 2), cv::Size(std::max(1, s.width / 2), std::max(1, s.height / 2)),
              static_cast<double>(rng() % 90), 0, 360, cv::Scalar(255), cv::FILLED);
  // A hole, so masks are not convex.
  cv::circle(m, cv::Point(static_cast<int>(rng() % static_cast<unsigned>(s.width)), static_cast<int>(rng() % static_cast<unsigned>(s.height))),
             std::max(1, s.width / 6), cv::Scalar(0), cv::FILLED);
  if (cv::countNonZero(m) < 2) m.setTo(255);
  return m;
}

const char* name(ScoreMethod m) { return m == ScoreMethod::l1 ? "l1" : m == ScoreMethod::l2 ? "l2" : "ncc"; }

}  // namespace

TEST_CASE("score maps equal the nested-loop reference, masked and unmasked") {
  std::mt19937 rng(1234);
  for (int trial = 0; trial < 40; ++trial) {
    const int iw = 20 + static_cast<int>(rng() % 50), ih = 20 + static_cast<int>(rng() % 50);
    const int tw = 3 + static_cast<int>(rng() % static_cast<unsigned>(iw - 3)), th = 3 + static_cast<int>(rng() % static_cast<unsigned>(ih - 3));
    cv::setRNGSeed(trial);
    const cv::Mat img = random_image(rng, iw, ih, trial % 2 == 0);
    const cv::Mat t = random_image(rng, tw, th, trial % 3 == 0);
    const cv::Mat mask = trial % 2 ? random_mask(rng, t.size()) : cv::Mat();
    for (ScoreMethod method : {ScoreMethod::l1, ScoreMethod::l2, ScoreMethod::ncc}) {
      CAPTURE(trial);
      CAPTURE(name(method));
      CAPTURE(iw); CAPTURE(ih); CAPTURE(tw); CAPTURE(th);
      const cv::Mat map = score_map(img, t, mask, method);
      REQUIRE(map.rows == ih - th + 1);
      REQUIRE(map.cols == iw - tw + 1);
      double worst = 0;
      for (int y = 0; y < map.rows; ++y)
        for (int x = 0; x < map.cols; ++x) {
          const double r = ref_score(img, t, mask, x, y, method);
          worst = std::max(worst, std::abs(map.at<double>(y, x) - r) / std::max(1.0, std::abs(r)));
        }
      CHECK(worst < 1e-9);
    }
  }
}

TEST_CASE("L2 and NCC equal cv::matchTemplate (TM_SQDIFF, TM_CCOEFF_NORMED), masked and unmasked") {
  std::mt19937 rng(99);
  for (int trial = 0; trial < 30; ++trial) {
    const int iw = 40 + static_cast<int>(rng() % 100), ih = 40 + static_cast<int>(rng() % 100);
    const int tw = 8 + static_cast<int>(rng() % 30), th = 8 + static_cast<int>(rng() % 30);
    cv::setRNGSeed(100 + trial);
    const cv::Mat img = random_image(rng, iw, ih, trial % 2 == 0);
    const cv::Mat t = random_image(rng, tw, th, trial % 2 == 0);
    const bool masked = trial % 2 == 1;
    const cv::Mat mask = masked ? random_mask(rng, t.size()) : cv::Mat();
    CAPTURE(trial); CAPTURE(masked); CAPTURE(iw); CAPTURE(ih); CAPTURE(tw); CAPTURE(th);

    cv::Mat cv_sq, cv_nc;
    cv::matchTemplate(img, t, cv_sq, cv::TM_SQDIFF, mask);
    cv::matchTemplate(img, t, cv_nc, cv::TM_CCOEFF_NORMED, mask);
    const cv::Mat sq = score_map(img, t, mask, ScoreMethod::l2);
    const cv::Mat nc = score_map(img, t, mask, ScoreMethod::ncc);
    double worst_sq = 0, worst_nc = 0;
    for (int y = 0; y < sq.rows; ++y)
      for (int x = 0; x < sq.cols; ++x) {
        const double a = sq.at<double>(y, x), b = cv_sq.at<float>(y, x);
        worst_sq = std::max(worst_sq, std::abs(a - b) / std::max(std::abs(a), 1.0));
        // Correlations lie in [-1, 1]: relative to that range.
        worst_nc = std::max(worst_nc, std::abs(nc.at<double>(y, x) - cv_nc.at<float>(y, x)));
      }
    CHECK(worst_sq < 1e-4);
    CHECK(worst_nc < 1e-4);
  }
}

TEST_CASE("similarities: identical window scores 1, flat template or window defined, ranges hold") {
  std::mt19937 rng(7);
  const cv::Mat t = random_image(rng, 24, 20, true);
  const cv::Mat flat(20, 24, CV_8UC1, cv::Scalar(120));
  for (ScoreMethod method : {ScoreMethod::l1, ScoreMethod::l2, ScoreMethod::ncc}) {
    CAPTURE(name(method));
    CHECK(similarity_map(t, t, cv::Mat(), method).at<double>(0, 0) == doctest::Approx(1.0));
    CHECK(similarity_map(flat, flat, cv::Mat(), method).at<double>(0, 0) == doctest::Approx(method == ScoreMethod::ncc ? 0.0 : 1.0));
    // A flat window against a textured template: no correlation, and far from identical.
    const double s = similarity_map(flat, t, cv::Mat(), method).at<double>(0, 0);
    if (method == ScoreMethod::ncc) CHECK(s == 0.0);
    else CHECK(s < 0.6);
    const cv::Mat big = random_image(rng, 60, 50, false);
    const cv::Mat sm = similarity_map(big, t, cv::Mat(), method);
    double lo = 0, hi = 0;
    cv::minMaxLoc(sm, &lo, &hi);
    CHECK(lo >= (method == ScoreMethod::ncc ? -1.0 : 0.0));
    CHECK(hi <= 1.0);
  }
  // A flat template under OpenCV's CCOEFF_NORMED scores 1 everywhere; ours scores 0.
  const cv::Mat img = random_image(rng, 40, 40, false);
  CHECK(similarity_map(img, flat(cv::Rect(0, 0, 10, 10)), cv::Mat(), ScoreMethod::ncc).at<double>(3, 3) == 0.0);
  // L2 similarity of a window with the template's mean and contrast equals its correlation:
  // the negated template (mirrored about its mean) has r = -1 and scores 0 under L2.
  cv::Mat neg;
  cv::Scalar mean = cv::mean(t);
  t.convertTo(neg, CV_8U, -1.0, 2 * mean[0]);
  CHECK(similarity_map(neg, t, cv::Mat(), ScoreMethod::l2).at<double>(0, 0) < 0.05);
}

TEST_CASE("AVX2 kernels equal the scalar kernels on rotated, masked span templates") {
  using namespace cell::vision::detail;
  const Kernels* avx = avx2_kernels();
  if (!avx) {
    MESSAGE("no AVX2 on this CPU; scalar kernels only");
    return;
  }
  std::mt19937 rng(5);
  for (int trial = 0; trial < 60; ++trial) {
    const int tw = 5 + static_cast<int>(rng() % 120), th = 5 + static_cast<int>(rng() % 120);
    cv::setRNGSeed(trial);
    const cv::Mat t = random_image(rng, tw, th, false);
    const cv::Mat mask = trial % 2 ? random_mask(rng, t.size()) : cv::Mat();
    SpanTemplate st;
    make_span_template(t, mask, static_cast<double>(rng() % 36000) / 100.0 - 180.0, 0.8 + 0.4 * static_cast<double>(rng() % 100) / 100.0, st);
    cv::Mat img = random_image(rng, st.box_w + 5, st.box_h + 3, false);
    // 255-heavy images stress the int32 lanes.
    if (trial % 5 == 0) img.setTo(255);
    CAPTURE(trial);
    for (int k = 0; k < 3; ++k) {
      const std::uint8_t* p = img.ptr<std::uint8_t>(k) + k;
      Sums a, b;
      scalar_kernels().sums(st, p, img.step[0], a);
      avx->sums(st, p, img.step[0], b);
      CHECK(a.ti == b.ti);
      CHECK(a.i == b.i);
      CHECK(a.ii == b.ii);
      CHECK(scalar_kernels().ti(st, p, img.step[0]) == avx->ti(st, p, img.step[0]));
      CHECK(scalar_kernels().sad(st, p, img.step[0]) == avx->sad(st, p, img.step[0]));
    }
  }
}

TEST_CASE("span template at 0 degrees is the template itself; n counts the care pixels") {
  using namespace cell::vision::detail;
  std::mt19937 rng(3);
  const cv::Mat t = random_image(rng, 37, 21, false);
  const cv::Mat mask = random_mask(rng, t.size());
  SpanTemplate st;
  make_span_template(t, mask, 0.0, 1.0, st);
  CHECK(st.box_w == 37);
  CHECK(st.box_h == 21);
  CHECK(st.n == cv::countNonZero(mask));
  CHECK(st.cx == doctest::Approx(18.0));
  CHECK(st.cy == doctest::Approx(10.0));
  // 90 degrees maps the template exactly (a transpose and flip).
  make_span_template(t, cv::Mat(), 90.0, 1.0, st);
  CHECK(st.box_w == 21);
  CHECK(st.box_h == 37);
  CHECK(st.full_box);
}

TEST_CASE("pyr_down equals cv::pyrDown on random sizes") {
  std::mt19937 rng(11);
  std::vector<std::uint16_t> scratch;
  for (int trial = 0; trial < 30; ++trial) {
    const int w = 2 + static_cast<int>(rng() % 200), h = 2 + static_cast<int>(rng() % 150);
    cv::setRNGSeed(trial);
    const cv::Mat img = random_image(rng, w, h, trial % 2 == 0);
    cv::Mat ours, theirs;
    cell::vision::detail::pyr_down(img, ours, scratch);
    cv::pyrDown(img, theirs);
    CAPTURE(w); CAPTURE(h);
    REQUIRE(ours.size() == theirs.size());
    CHECK(cv::norm(ours, theirs, cv::NORM_INF) == 0);
  }
}

TEST_CASE("screening, best-map and pyramid-row kernels: AVX2 (and AVX-VNNI) equal scalar equal the direct sum") {
  using namespace cell::vision::detail;
  std::mt19937 rng(21);
  const Kernels* avx = avx2_kernels();
  const Kernels* vnni = avx2_vnni_kernels();
  if (!vnni) MESSAGE("no AVX-VNNI on this CPU; its screen is not compared");
  for (int trial = 0; trial < 20; ++trial) {
    const int tw = 8 + static_cast<int>(rng() % 30), th = 8 + static_cast<int>(rng() % 30);
    cv::setRNGSeed(trial);
    const cv::Mat t = random_image(rng, tw, th, true);
    const cv::Mat mask = trial % 2 ? random_mask(rng, t.size()) : cv::Mat();
    SpanTemplate st;
    make_span_template(t, mask, static_cast<double>(rng() % 360), 1.0, st);
    QuadTemplate qt;
    make_quad_template(st, t.size(), qt);
    // Zero-sum int8 taps within the bound the kernels rely on: a flat window correlates to 0.
    long tap_sum = 0;
    int tap_max = 0;
    for (std::int32_t v : qt.taps)
      for (int q = 0; q < 4; ++q) {
        const int tap = static_cast<std::int8_t>(static_cast<std::uint32_t>(v) >> (8 * q));
        tap_sum += tap;
        tap_max = std::max(tap_max, std::abs(tap));
      }
    CHECK(tap_sum == 0);
    CHECK(tap_max <= kMaxScreenTap);
    CHECK(tap_max >= kMaxScreenTap - 2);  // the largest deviation uses the full int8 range
    cv::Mat img = random_image(rng, st.box_w + 20, st.box_h + 9, false);
    // 255-heavy images stress the int16 pair sums of maddubs.
    if (trial % 4 == 0) img.setTo(255, img > 100);
    std::size_t stride = 0;
    std::vector<std::uint32_t> qr;
    build_quad_rows(img, qr, stride);
    const int nx = img.cols - st.box_w + 1;
    const std::size_t ostride = stride;
    std::vector<std::int32_t> a(4 * ostride), b(4 * ostride), c(4 * ostride);
    scalar_kernels().screen(qt, qr.data(), stride, 1, nx, a.data(), ostride);
    if (avx) avx->screen(qt, qr.data(), stride, 1, nx, b.data(), ostride);
    if (vnni) vnni->screen(qt, qr.data(), stride, 1, nx, c.data(), ostride);
    CAPTURE(trial);
    for (int r = 0; r < 4 && 1 + r + st.box_h <= img.rows; ++r)
      for (int x = 0; x < nx; ++x) {
        long direct = 0;
        for (std::size_t k = 0; k < qt.taps.size(); ++k)
          for (int q = 0; q < 4; ++q) {
            const int tap = static_cast<std::int8_t>(static_cast<std::uint32_t>(qt.taps[k]) >> (8 * q));
            const int yy = 1 + r + qt.dy[k], xx = x + qt.dx[k] + q;
            if (xx < img.cols) direct += tap * img.at<uchar>(yy, xx);
          }
        const std::size_t i = static_cast<std::size_t>(r) * ostride + static_cast<std::size_t>(x);
        CHECK(a[i] == direct);
        if (avx) CHECK(b[i] == direct);
        if (vnni) CHECK(c[i] == direct);
      }
    if (!avx) continue;
    std::vector<float> inv(static_cast<std::size_t>(nx)), best1(inv.size(), -1.0f), best2(inv.size(), -1.0f);
    std::vector<int> p1(inv.size(), 7), p2(inv.size(), 7);
    for (float& v : inv) v = static_cast<float>(rng() % 100) / 1000.0f;
    scalar_kernels().update_best(a.data(), inv.data(), 1e-3f, nx, best1.data(), p1.data(), 3);
    avx->update_best(a.data(), inv.data(), 1e-3f, nx, best2.data(), p2.data(), 3);
    CHECK(best1 == best2);
    CHECK(p1 == p2);
    std::vector<std::uint16_t> h1(static_cast<std::size_t>((img.cols + 1) / 2)), h2(h1.size());
    scalar_kernels().pyr_row_h(img.ptr<uchar>(0), img.cols, h1.data(), static_cast<int>(h1.size()));
    avx->pyr_row_h(img.ptr<uchar>(0), img.cols, h2.data(), static_cast<int>(h2.size()));
    CHECK(h1 == h2);
  }
}

// The top screen's exact windows: 1 / sd over care runs from row prefix sums, against a direct
// sum over the image's pixels in double; every kernel gives the same floats.
TEST_CASE("care-run window statistics equal a direct computation, in every kernel") {
  using namespace cell::vision::detail;
  std::mt19937 rng(31);
  const Kernels* avx = avx2_kernels();
  for (int trial = 0; trial < 24; ++trial) {
    const int w = 40 + static_cast<int>(rng() % 60), h = 30 + static_cast<int>(rng() % 30);
    cv::Mat img = random_image(rng, w, h, trial % 3 == 0);
    if (trial % 5 == 0) img.setTo(200);                                        // flat: 1 / sd is 0
    if (trial % 5 == 1) img(cv::Rect(0, 0, w / 2, h)).setTo(255);               // half flat, bright
    const std::size_t pw = static_cast<std::size_t>(w) + 1;
    std::vector<std::int32_t> pre1(pw * static_cast<std::size_t>(h), 0), pre2(pre1.size(), 0);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const std::int32_t v = img.at<uchar>(y, x);
        pre1[static_cast<std::size_t>(y) * pw + static_cast<std::size_t>(x) + 1] = pre1[static_cast<std::size_t>(y) * pw + static_cast<std::size_t>(x)] + v;
        pre2[static_cast<std::size_t>(y) * pw + static_cast<std::size_t>(x) + 1] = pre2[static_cast<std::size_t>(y) * pw + static_cast<std::size_t>(x)] + v * v;
      }
    // A ring-like pose: each box row one or two runs.
    const int bw = 8 + static_cast<int>(rng() % 16), bh = 6 + static_cast<int>(rng() % 12);
    std::vector<CareRun> runs;
    std::int64_t care = 0;
    for (int r = 0; r < bh; ++r) {
      const int a = static_cast<int>(rng() % static_cast<unsigned>(bw / 2)), len = 1 + static_cast<int>(rng() % static_cast<unsigned>(bw / 2 - 0));
      runs.push_back({r, a, std::min(len, bw - a)});
      care += runs.back().len;
      if (r % 2 == 0 && a + len + 2 < bw) {
        runs.push_back({r, a + len + 1, bw - a - len - 1});
        care += runs.back().len;
      }
    }
    const int y = static_cast<int>(rng() % static_cast<unsigned>(h - bh + 1)), nx = w - bw + 1;
    const int x0 = static_cast<int>(rng() % 3), n = nx - x0;
    const CareRows rows{runs.data(), runs.size(), care};
    std::vector<float> a(static_cast<std::size_t>(n)), b(a.size(), -1.0f);
    scalar_kernels().care_inv_sd(rows, pre1.data(), pre2.data(), pw, y, x0, n, a.data());
    if (avx) avx->care_inv_sd(rows, pre1.data(), pre2.data(), pw, y, x0, n, b.data());
    CAPTURE(trial);
    int flat = 0;
    for (int i = 0; i < n; ++i) {
      double s1 = 0, s2 = 0;
      for (const CareRun& r : runs)
        for (int k = 0; k < r.len; ++k) {
          const double v = img.at<uchar>(y + r.dy, x0 + i + r.dx + k);
          s1 += v;
          s2 += v * v;
        }
      const double var = s2 / static_cast<double>(care) - (s1 / static_cast<double>(care)) * (s1 / static_cast<double>(care));
      const double want = var > 0.25 ? 1.0 / std::sqrt(var) : 0.0;
      flat += want == 0.0;
      CHECK(a[static_cast<std::size_t>(i)] == doctest::Approx(want).epsilon(1e-6));
      if (avx) CHECK(b[static_cast<std::size_t>(i)] == a[static_cast<std::size_t>(i)]);
    }
    if (trial % 5 == 0) CHECK(flat == n);
  }
}

TEST_CASE("masked scores on flat windows are finite (OpenCV's masked modes gave NaN/inf there)") {
  std::mt19937 rng(8);
  cv::Mat img(40, 40, CV_8UC1, cv::Scalar(90));
  const cv::Mat t = random_image(rng, 12, 12, true);
  const cv::Mat mask = random_mask(rng, t.size());
  for (ScoreMethod method : {ScoreMethod::l1, ScoreMethod::l2, ScoreMethod::ncc}) {
    const cv::Mat m = similarity_map(img, t, mask, method);
    CHECK(cv::checkRange(m));
    if (method == ScoreMethod::ncc) CHECK(cv::countNonZero(m != 0) == 0);
  }
  // L2 is computed from exact integer sums: never negative, exactly 0 on the template itself.
  cv::Mat scene = random_image(rng, 40, 40, false);
  t.copyTo(scene(cv::Rect(5, 7, 12, 12)));
  const cv::Mat l2 = score_map(scene, t, mask, ScoreMethod::l2);
  double lo = 0;
  cv::minMaxLoc(l2, &lo);
  CHECK(lo == 0.0);
  CHECK(l2.at<double>(7, 5) == 0.0);
}

TEST_CASE("warp_bilinear: AVX2 gives the scalar kernel's bytes, both within a grey level of cv::warpAffine") {
  std::mt19937 rng(77);
  cv::Mat img(240, 320, CV_8UC1);
  cv::randu(img, 0, 256);
  cv::GaussianBlur(img, img, cv::Size(0, 0), 1.5);
  const detail::Kernels* avx2 = detail::avx2_kernels();
  for (int trial = 0; trial < 20; ++trial) {
    const double a = (static_cast<double>(rng() % 36000) / 100.0) * CV_PI / 180.0;
    const double sc = 0.8 + static_cast<double>(rng() % 40) / 100.0;
    // Trials 0..9 well inside the image; 10..19 run off its edges (the replicated border).
    const double cx = static_cast<double>(trial < 10 ? 100 + rng() % 120 : rng() % 320);
    const double cy = static_cast<double>(trial < 10 ? 80 + rng() % 80 : rng() % 240);
    const cv::Size out_size(37 + static_cast<int>(rng() % 60), 29 + static_cast<int>(rng() % 60));
    const float w[6] = {static_cast<float>(sc * std::cos(a)), static_cast<float>(sc * std::sin(a)), static_cast<float>(cx),
                        static_cast<float>(-sc * std::sin(a)), static_cast<float>(sc * std::cos(a)), static_cast<float>(cy)};
    cv::Mat scalar(out_size, CV_8UC1), vec(out_size, CV_8UC1), ref;
    detail::scalar_kernels().warp_bilinear(img, w, scalar);
    const cv::Matx23d m(w[0], w[1], w[2], w[3], w[4], w[5]);
    cv::warpAffine(img, ref, cv::Mat(m), out_size, cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_REPLICATE);
    CAPTURE(trial);
    CHECK(cv::norm(scalar, ref, cv::NORM_INF) <= 1.0);
    if (avx2) {
      avx2->warp_bilinear(img, w, vec);
      CHECK(cv::norm(scalar, vec, cv::NORM_INF) == 0.0);
    }
  }
}
