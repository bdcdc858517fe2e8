// Matcher benchmark (single thread). Prints one JSON object on stdout.
// Baselines are measured in the same run: cv::matchTemplate (TM_CCOEFF_NORMED) for search,
// a plain memory read for kernel throughput.
#include <sched.h>
#include <sys/resource.h>
#include <time.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <numeric>
#include <random>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "cell/vision/match.hpp"
#include "cell/vision/verify.hpp"
#include "kernels.hpp"

// ---- allocation counter: every malloc-family call while counting is on ----------------------
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void __libc_free(void*);
}
namespace {
std::atomic<long> g_allocs{0};
std::atomic<bool> g_counting{false};
void note() {
  if (g_counting.load(std::memory_order_relaxed)) g_allocs.fetch_add(1, std::memory_order_relaxed);
}
}  // namespace
extern "C" {
void* malloc(std::size_t n) { note(); return __libc_malloc(n); }
void* calloc(std::size_t a, std::size_t b) { note(); return __libc_calloc(a, b); }
void* realloc(void* p, std::size_t n) { note(); return __libc_realloc(p, n); }
void free(void* p) { __libc_free(p); }
int posix_memalign(void** out, std::size_t align, std::size_t n) {
  note();
  *out = __libc_memalign(align, n);
  return *out ? 0 : 12;
}
void* aligned_alloc(std::size_t align, std::size_t n) { note(); return __libc_memalign(align, n); }
void* memalign(std::size_t align, std::size_t n) { note(); return __libc_memalign(align, n); }
}

using namespace cell::vision;
// Timings are the calling thread's CPU time: the benchmark is single-threaded and shares its
// cores with other work, whose time slices must not count. The headline figures also carry the
// wall-clock median of the same runs.
struct Clock {
  using duration = std::chrono::nanoseconds;
  using rep = duration::rep;
  using period = duration::period;
  using time_point = std::chrono::time_point<Clock>;
  static constexpr bool is_steady = true;
  static time_point now() {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return time_point(duration(static_cast<rep>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec));
  }
};
using Wall = std::chrono::steady_clock;
using nlohmann::json;

namespace {

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

double wall_ms_since(Wall::time_point t0) {
  return std::chrono::duration<double, std::milli>(Wall::now() - t0).count();
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

cv::Mat texture(int w, int h, int seed, double sigma) {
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

struct Truth {
  double x, y, angle;
};

// A belt texture with the template pasted at a known pose (its rotated footprint only).
cv::Mat scene_with(const cv::Mat& templ, cv::Size size, const Truth& t, int seed) {
  cv::Mat scene = texture(size.width, size.height, seed, 1.0);
  const cv::Point2d c((templ.cols - 1) / 2.0, (templ.rows - 1) / 2.0);
  cv::Mat a = cv::getRotationMatrix2D(c, t.angle, 1.0);
  a.at<double>(0, 2) += t.x - c.x;
  a.at<double>(1, 2) += t.y - c.y;
  cv::Mat w, m;
  cv::warpAffine(templ, w, a, size, cv::INTER_LINEAR);
  cv::warpAffine(cv::Mat(templ.size(), CV_8UC1, cv::Scalar(255)), m, a, size, cv::INTER_NEAREST);
  cv::erode(m, m, cv::Mat());
  w.copyTo(scene, m);
  return scene;
}

// The box of the part's footprint in the scene (the care mask placed at the pose): what the
// detector reports for a whole part.
cv::Rect part_box(const cv::Mat& mask, cv::Size size, const Truth& t) {
  const cv::Point2d c((mask.cols - 1) / 2.0, (mask.rows - 1) / 2.0);
  cv::Mat a = cv::getRotationMatrix2D(c, t.angle, 1.0);
  a.at<double>(0, 2) += t.x - c.x;
  a.at<double>(1, 2) += t.y - c.y;
  cv::Mat placed;
  cv::warpAffine(mask, placed, a, size, cv::INTER_NEAREST);
  return cv::boundingRect(placed);
}

// The cell locates a part with a relaxed minimum score (inspector.cpp: min(recipe, 0.3)) so a
// damaged part is reported as low_score rather than no_match.
constexpr double kCellMinScore = 0.3;

double angle_err(double a, double b) {
  double d = std::fmod(a - b, 360.0);
  if (d > 180) d -= 360;
  if (d < -180) d += 360;
  return std::abs(d);
}

double cv_match_ms(const cv::Mat& img, const cv::Mat& templ, int reps, cv::Point* peak = nullptr) {
  std::vector<double> t;
  cv::Mat r;
  for (int i = 0; i < reps; ++i) {
    const auto t0 = Clock::now();
    cv::matchTemplate(img, templ, r, cv::TM_CCOEFF_NORMED);
    t.push_back(ms_since(t0));
  }
  if (peak) cv::minMaxLoc(r, nullptr, nullptr, nullptr, peak);
  return median(t);
}

// Full-turn search on `runs` scenes; baseline = matchTemplate per 1-degree step (timed on a few
// angles including the template rotation, scaled to 360).
json full_turn(cv::Size frame, int runs, int baseline_angles) {
  const cv::Mat templ = texture(128, 128, 1, 2.0);
  const MatchModel model = MatchModel::train(templ, cv::Mat(), ModelParams{});
  Searcher searcher;
  std::mt19937 rng(static_cast<unsigned>(frame.width));
  std::uniform_real_distribution<double> ux(100, frame.width - 100), uy(100, frame.height - 100), ua(-180, 180);
  std::vector<double> times;
  double worst_px = 0, worst_deg = 0;
  int misses = 0;
  std::vector<Match> out;
  std::vector<cv::Mat> scenes;
  std::vector<Truth> truths;
  for (int i = 0; i < runs; ++i) {
    truths.push_back({ux(rng), uy(rng), ua(rng)});
    scenes.push_back(scene_with(templ, frame, truths.back(), 100 + i));
  }
  searcher.find(model, scenes[0], SearchParams{}, out);  // warm
  // The same searches with the plain AVX2 kernels, for CPUs without AVX-VNNI.
  std::vector<double> avx2_times;
  if (detail::avx2_vnni_kernels() && detail::avx2_kernels()) {
    detail::override_best_kernels(detail::avx2_kernels());
    for (int i = 0; i < runs; ++i) {
      const auto t0 = Clock::now();
      searcher.find(model, scenes[static_cast<std::size_t>(i)], SearchParams{}, out);
      avx2_times.push_back(ms_since(t0));
    }
    detail::override_best_kernels(nullptr);
  }
  std::vector<double> wall_times;
  for (int i = 0; i < runs; ++i) {
    const auto w0 = Wall::now();
    const auto t0 = Clock::now();
    searcher.find(model, scenes[static_cast<std::size_t>(i)], SearchParams{}, out);
    times.push_back(ms_since(t0));
    wall_times.push_back(wall_ms_since(w0));
    const Truth& t = truths[static_cast<std::size_t>(i)];
    if (out.empty()) {
      ++misses;
      continue;
    }
    worst_px = std::max(worst_px, std::hypot(out[0].center_px.x - t.x, out[0].center_px.y - t.y));
    worst_deg = std::max(worst_deg, angle_err(out[0].angle_deg, t.angle));
  }
  // Baseline: rotate the template, then one matchTemplate, per angle.
  std::vector<double> per_angle;
  cv::Mat rot, r;
  for (int k = 0; k < baseline_angles; ++k) {
    const auto t0 = Clock::now();
    const cv::Mat a = cv::getRotationMatrix2D(cv::Point2f(63.5f, 63.5f), k * 37.0, 1.0);
    cv::warpAffine(templ, rot, a, templ.size());
    cv::matchTemplate(scenes[0], rot, r, cv::TM_CCOEFF_NORMED);
    per_angle.push_back(ms_since(t0));
  }
  const double base = median(per_angle) * 360;
  const double med = median(times);
  json avx2_only = avx2_times.empty() ? json() : json(median(avx2_times));
  return {{"frame", std::to_string(frame.width) + "x" + std::to_string(frame.height)},
          {"kernels", detail::best_kernels().name},
          {"median_ms_plain_avx2_kernels", avx2_only},
          {"template_px", 128},
          {"angle_range_deg", 360},
          {"runs", runs},
          {"median_ms", med},
          {"median_wall_ms", median(wall_times)},
          {"max_ms", *std::max_element(times.begin(), times.end())},
          {"baseline", "cv::matchTemplate TM_CCOEFF_NORMED per 1-degree step, rotated template"},
          {"baseline_ms_per_angle", median(per_angle)},
          {"baseline_ms_360_angles", base},
          {"speedup", base / med},
          {"misses", misses},
          {"worst_position_error_px", worst_px},
          {"worst_angle_error_deg", worst_deg},
          {"pyramid_levels", model.pyramid_levels()},
          {"model_bytes", model.memory_bytes()}};
}

// Sub-pixel accuracy over many scenes, the grid's parabola fit alone against that fit aligned by
// least squares (the default), with each mode's search time.
json accuracy(int scenes) {
  const cv::Mat templ = texture(128, 128, 1, 2.0);
  const MatchModel model = MatchModel::train(templ, cv::Mat(), ModelParams{});
  std::mt19937 rng(4242);
  std::uniform_real_distribution<double> ux(100, 540), uy(100, 380), ua(-180, 180);
  std::vector<cv::Mat> images;
  std::vector<Truth> truths;
  for (int i = 0; i < scenes; ++i) {
    truths.push_back({ux(rng), uy(rng), ua(rng)});
    images.push_back(scene_with(templ, cv::Size(640, 480), truths.back(), 500 + i));
  }
  Searcher searcher;
  std::vector<Match> out;
  json j = {{"frame", "640x480"}, {"template_px", 128}, {"angle_range_deg", 360}, {"scenes", scenes},
            {"renderer", "cv::warpAffine INTER_LINEAR of the template onto a belt texture"}};
  const std::pair<const char*, SearchParams::Subpixel> modes[] = {
      {"interpolation", SearchParams::Subpixel::interpolation}, {"least_squares", SearchParams::Subpixel::least_squares}};
  for (const auto& [name, mode] : modes) {
    SearchParams sp;
    sp.subpixel = mode;
    std::vector<double> times, px, deg;
    int misses = 0;
    for (int i = 0; i < scenes; ++i) {
      const auto t0 = Clock::now();
      searcher.find(model, images[static_cast<std::size_t>(i)], sp, out);
      times.push_back(ms_since(t0));
      const Truth& t = truths[static_cast<std::size_t>(i)];
      if (out.empty()) {
        ++misses;
        continue;
      }
      px.push_back(std::hypot(out[0].center_px.x - t.x, out[0].center_px.y - t.y));
      deg.push_back(angle_err(out[0].angle_deg, t.angle));
    }
    const auto mean = [](const std::vector<double>& v) {
      return v.empty() ? 0.0 : std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
    };
    j[name] = {{"misses", misses},
               {"worst_position_error_px", px.empty() ? 0.0 : *std::max_element(px.begin(), px.end())},
               {"mean_position_error_px", mean(px)},
               {"worst_angle_error_deg", deg.empty() ? 0.0 : *std::max_element(deg.begin(), deg.end())},
               {"mean_angle_error_deg", mean(deg)},
               {"median_ms", median(times)}};
  }
  return j;
}

json translation_only() {
  const cv::Mat templ = texture(128, 128, 2, 2.0);
  ModelParams mp;
  mp.angle_min_deg = mp.angle_max_deg = 0;
  const MatchModel model = MatchModel::train(templ, cv::Mat(), mp);
  // Integer top-left so both peaks are exact pixels: centre = top-left + 63.5.
  const cv::Mat scene = scene_with(templ, cv::Size(640, 480), {301.5, 222.5, 0}, 7);
  Searcher searcher;
  std::vector<Match> out;
  searcher.find(model, scene, SearchParams{}, out);
  std::vector<double> times;
  for (int i = 0; i < 50; ++i) {
    const auto t0 = Clock::now();
    searcher.find(model, scene, SearchParams{}, out);
    times.push_back(ms_since(t0));
  }
  cv::Point peak;
  const double base = cv_match_ms(scene, templ, 7, &peak);
  const double med = median(times);
  const cv::Point2d cv_centre(peak.x + 63.5, peak.y + 63.5);
  const bool same = !out.empty() && std::abs(out[0].center_px.x - cv_centre.x) < 0.25 &&
                    std::abs(out[0].center_px.y - cv_centre.y) < 0.25;
  return {{"frame", "640x480"},
          {"template_px", 128},
          {"median_ms", med},
          {"baseline", "one cv::matchTemplate TM_CCOEFF_NORMED call"},
          {"baseline_ms", base},
          {"speedup", base / med},
          {"same_peak", same},
          {"our_centre", out.empty() ? json() : json{out[0].center_px.x, out[0].center_px.y}},
          {"opencv_centre", {cv_centre.x, cv_centre.y}}};
}

// One ~100 px part in a 640x480 frame, searched as the cell searches it: the window is
// search_window() of the part's box (what the detector reports: the box of its footprint), any
// angle, the cell's relaxed minimum score, one match; then verify.
json inspection() {
  cv::Mat templ(100, 100, CV_8UC1, cv::Scalar(60));
  cv::Mat mask(100, 100, CV_8UC1, cv::Scalar(0));
  cv::circle(mask, cv::Point(50, 50), 47, cv::Scalar(255), cv::FILLED);
  const cv::Mat face = texture(100, 100, 3, 2.0);
  face.copyTo(templ, mask);
  const MatchModel model = MatchModel::train(templ, mask, ModelParams{});
  const Truth t{321.3, 240.6, 77.0};
  const cv::Mat scene = scene_with(templ, cv::Size(640, 480), t, 9);
  const cv::Rect blob = part_box(mask, scene.size(), t);
  SearchParams sp;
  sp.roi = search_window(blob, model, scene.size());
  sp.min_score = kCellMinScore;
  Searcher searcher;
  std::vector<Match> out;
  searcher.find(model, scene, sp, out);
  const Verifier verifier(model, VerifyParams{});  // prepared when the recipe loads, as the cell does
  std::size_t defects = 0;
  struct Times {
    std::vector<double> locate_ms, total_ms, total_wall_ms;
  };
  auto run = [&](Times& into) {
    for (int i = 0; i < 200; ++i) {
      const auto w0 = Wall::now();
      const auto t0 = Clock::now();
      searcher.find(model, scene, sp, out);
      into.locate_ms.push_back(ms_since(t0));
      if (!out.empty()) defects += verifier.verify(scene, out[0]).defects.size();
      into.total_ms.push_back(ms_since(t0));
      into.total_wall_ms.push_back(wall_ms_since(w0));
    }
  };
  Times warm, all;
  run(warm);
  run(all);
  // Again pinned to each CPU in turn: on a shared (virtual) machine the cores need not run alike,
  // and a cell pins its inspection thread.
  json per_cpu = json::array();
  cpu_set_t allowed;
  CPU_ZERO(&allowed);
  if (sched_getaffinity(0, sizeof(allowed), &allowed) == 0) {
    for (int cpu = 0; cpu < CPU_SETSIZE; ++cpu) {
      if (!CPU_ISSET(cpu, &allowed)) continue;
      cpu_set_t one;
      CPU_ZERO(&one);
      CPU_SET(cpu, &one);
      if (sched_setaffinity(0, sizeof(one), &one) != 0) continue;
      Times pinned;
      run(pinned);
      per_cpu.push_back({{"cpu", cpu},
                         {"locate_median_ms", median(pinned.locate_ms)},
                         {"locate_and_verify_median_ms", median(pinned.total_ms)}});
    }
    sched_setaffinity(0, sizeof(allowed), &allowed);
  }
  // Baseline: one masked cv::matchTemplate over the same window at the right angle only.
  const cv::Rect region = cv::Rect(sp.roi.x - 50, sp.roi.y - 50, sp.roi.width + 100, sp.roi.height + 100) &
                          cv::Rect(0, 0, scene.cols, scene.rows);
  cv::Mat r;
  std::vector<double> base;
  for (int i = 0; i < 5; ++i) {
    const auto t0 = Clock::now();
    cv::matchTemplate(scene(region), templ, r, cv::TM_CCOEFF_NORMED, mask);
    base.push_back(ms_since(t0));
  }
  return {{"part_px", 100},
          {"blob_px", {blob.x, blob.y, blob.width, blob.height}},
          {"window_px", {sp.roi.x, sp.roi.y, sp.roi.width, sp.roi.height}},
          {"window", "search_window(blob), as the cell: the blob grown by a quarter of the template, narrowed to "
                     "the centres whose template box reaches every side of the blob"},
          {"min_score", sp.min_score},
          {"position_error_px", out.empty() ? -1.0 : std::hypot(out[0].center_px.x - t.x, out[0].center_px.y - t.y)},
          {"angle_error_deg", out.empty() ? -1.0 : angle_err(out[0].angle_deg, t.angle)},
          {"angle_range_deg", 360},
          {"locate_median_ms", median(all.locate_ms)},
          {"locate_and_verify_median_ms", median(all.total_ms)},
          {"locate_and_verify_median_wall_ms", median(all.total_wall_ms)},
          {"pinned", per_cpu},
          {"found", !out.empty()},
          {"defects_on_good_part", defects},
          {"baseline", "one masked cv::matchTemplate TM_CCOEFF_NORMED over the window, one angle"},
          {"baseline_ms", median(base)}};
}

double memory_read_gbps() {
  const std::size_t n = std::size_t{256} << 20;  // bytes, far beyond the caches
  std::vector<std::uint64_t> buf(n / 8, 1);
  std::uint64_t sum = 0;
  std::vector<double> gbps;
  for (int rep = 0; rep < 5; ++rep) {
    const auto t0 = Clock::now();
    sum += std::accumulate(buf.begin(), buf.end(), std::uint64_t{0});
    gbps.push_back(static_cast<double>(n) / (ms_since(t0) * 1e6));
  }
  if (sum == 42) std::cerr << "";
  return median(gbps);
}

json kernels() {
  using namespace cell::vision::detail;
  const cv::Mat templ = texture(128, 128, 4, 2.0);
  const cv::Mat img = texture(640, 480, 5, 1.0);
  SpanTemplate st;
  make_span_template(templ, cv::Mat(), 0.0, 1.0, st);
  json out = json::object();
  // The top-level screen: one 16 px pose (the 128 px template's top level) over a 160 x 128 image.
  SpanTemplate top_pose;
  cv::Mat top_templ;
  cv::resize(templ, top_templ, cv::Size(16, 16), 0, 0, cv::INTER_AREA);
  make_span_template(top_templ, cv::Mat(), 30.0, 1.0, top_pose);
  QuadTemplate quads;
  make_quad_template(top_pose, top_templ.size(), quads);
  cv::Mat top_img;
  cv::resize(img, top_img, cv::Size(160, 128), 0, 0, cv::INTER_AREA);
  std::vector<std::uint32_t> qr;
  std::size_t qstride = 0;
  build_quad_rows(top_img, qr, qstride);
  std::vector<std::int32_t> num(4 * qstride);
  for (const Kernels* k : {&scalar_kernels(), avx2_kernels(), avx2_vnni_kernels()}) {
    if (!k) continue;
    const int nx = top_img.cols - top_pose.box_w + 1, ny = top_img.rows - top_pose.box_h + 1;
    std::int64_t macs = 0;
    const auto ts = Clock::now();
    for (int rep = 0; rep < 20; ++rep)
      for (int y0 = 0; y0 + 4 <= ny; y0 += 4) {
        k->screen(quads, qr.data(), qstride, y0, nx, num.data(), qstride);
        macs += 4 * static_cast<std::int64_t>(quads.taps.size()) * 4 * ((nx + 15) / 16 * 16);
      }
    const double screen_gmacs = static_cast<double>(macs) / (ms_since(ts) / 1e3) / 1e9;
    if (num[0] == 42) std::cerr << "";
    if (k == avx2_vnni_kernels()) {
      out[k->name] = {{"screen_gmacs_per_s", screen_gmacs}};
      continue;
    }
    std::int64_t guard = 0;
    std::int64_t comparisons = 0;
    const auto t0 = Clock::now();
    for (int y = 0; y + 128 <= img.rows; y += 3)
      for (int x = 0; x + 128 <= img.cols; x += 3) {
        guard += k->sad(st, img.ptr<std::uint8_t>(y) + x, img.step[0]);
        comparisons += st.n;
      }
    const double l1_s = ms_since(t0) / 1e3;
    std::int64_t c2 = 0;
    const auto t1 = Clock::now();
    for (int y = 0; y + 128 <= img.rows; y += 3)
      for (int x = 0; x + 128 <= img.cols; x += 3) {
        Sums s;
        k->sums(st, img.ptr<std::uint8_t>(y) + x, img.step[0], s);
        guard += s.ii - 2 * s.ti;
        c2 += st.n;
      }
    const double l2_s = ms_since(t1) / 1e3;
    if (guard == 42) std::cerr << "";
    out[k->name] = {{"l1_gcomparisons_per_s", static_cast<double>(comparisons) / l1_s / 1e9},
                    {"l2_ncc_sums_gcomparisons_per_s", static_cast<double>(c2) / l2_s / 1e9},
                    {"screen_gmacs_per_s", screen_gmacs}};
  }
  out["memory_read_gbytes_per_s"] = memory_read_gbps();
  out["note"] = "one comparison reads one image byte (plus template and mask bytes from cache); "
                "screen: top-level screening multiply-adds (u8 pixel x s8 tap), 16 px pose over 160x128";
  return out;
}

json memory() {
  const cv::Mat templ = texture(128, 128, 1, 2.0);
  const MatchModel model = MatchModel::train(templ, cv::Mat(), ModelParams{});
  const cv::Mat scene = scene_with(templ, cv::Size(640, 480), {300, 200, 45}, 11);
  Searcher searcher;
  std::vector<Match> out;
  out.reserve(16);
  searcher.find(model, scene, SearchParams{}, out);
  searcher.find(model, scene, SearchParams{}, out);
  g_allocs = 0;
  g_counting = true;
  for (int i = 0; i < 10; ++i) searcher.find(model, scene, SearchParams{}, out);
  g_counting = false;
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  // Model sizes over a full turn for the sizes the issue names (textured square templates),
  // trained after the peak resident memory was read.
  json sizes = json::object();
  for (int px : {100, 128, 200}) {
    const MatchModel m = MatchModel::train(texture(px, px, 20 + px, 2.0), cv::Mat(), ModelParams{});
    sizes[std::to_string(px) + "px"] = m.memory_bytes();
  }

  return {{"model_bytes_128px_full_turn", model.memory_bytes()},
          {"model_bytes_full_turn", sizes},
          {"model_limit_bytes", 32u << 20},
          {"allocations_in_10_warm_searches", g_allocs.load()},
          {"peak_rss_bytes", static_cast<long>(ru.ru_maxrss) * 1024}};
}

}  // namespace

int main(int argc, char** argv) {
  cv::setNumThreads(1);
  // Usage: bench_match [--quick] [SECTION...]; no section = all (sections: the JSON keys below).
  bool quick = false;
  std::vector<std::string> only;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--quick") == 0) quick = true;
    else only.emplace_back(argv[i]);
  }
  const auto wanted = [&](const std::string& key) {
    return only.empty() || std::find(only.begin(), only.end(), key) != only.end();
  };
  json j;
  j["bench"] = "vision.match";
  j["kernels_isa"] = detail::best_kernels().name;
  j["threads"] = 1;
  j["clock"] = "thread CPU time (CLOCK_THREAD_CPUTIME_ID); *_wall_ms: steady_clock over the same runs";
  j["mode"] = quick ? "quick" : "full";
  if (wanted("full_turn_640x480")) j["full_turn_640x480"] = full_turn(cv::Size(640, 480), quick ? 5 : 21, quick ? 3 : 7);
  if (wanted("full_turn_1280x1024"))
    j["full_turn_1280x1024"] = full_turn(cv::Size(1280, 1024), quick ? 3 : 11, quick ? 1 : 3);
  if (wanted("accuracy_640x480")) j["accuracy_640x480"] = accuracy(quick ? 40 : 200);
  if (wanted("translation_only_640x480")) j["translation_only_640x480"] = translation_only();
  if (wanted("inspection_100px")) j["inspection_100px"] = inspection();
  if (wanted("memory")) j["memory"] = memory();  // before the bandwidth test's large buffer raises the peak RSS
  if (wanted("kernels")) j["kernels"] = kernels();
  std::cout << j.dump(2) << "\n";
  return 0;
}
