// The beverage can lying on the belt with its axis across the belt, seen from above: a 66 mm
// cylinder 115 mm long (neck and double seam at the top end, a rounded bottom), aluminium with a
// printed label, lit from the top left so a bright highlight stripe runs along the axis.
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "render_detail.hpp"

namespace cell::sim::detail {
namespace {

constexpr double kRadius = 33.0;
constexpr double kHalfLength = 57.5;
constexpr double kLabelZ0 = -47.0;  // label band along the axis (part-local v)
constexpr double kLabelZ1 = 50.0;
constexpr double kLabelHalfS = kPi * kRadius / 2.0;  // visible half of the circumference

// Silhouette half-width across the axis at position v, and its slope (for the surface normal).
double half_width(double v, double& slope) {
  slope = 0.0;
  if (v < -kHalfLength || v > kHalfLength) return 0.0;
  if (v < -54.5) {  // double seam at the top end: a small rolled torus
    const double t = (v + 56.0) / 1.5;
    const double q = std::sqrt(std::max(1.0 - t * t, 1e-4));
    slope = std::clamp(-0.8 * t / (1.5 * q), -3.0, 3.0);
    return 27.0 + 0.8 * q;
  }
  if (v < -49.0) {  // neck: conical shoulder up to the full diameter
    const double t = (v + 54.5) / 5.5;
    slope = 6.0 * 6.0 * t * (1.0 - t) / 5.5;
    return 27.0 + 6.0 * t * t * (3.0 - 2.0 * t);
  }
  if (v <= 53.0) return kRadius;
  const double t = (v - 53.0) / 4.5;  // rounded bottom edge
  const double q = std::sqrt(std::max(1.0 - t * t, 1e-4));
  slope = std::clamp(-4.0 * t / (4.5 * q), -3.0, 3.0);
  return 29.0 + 4.0 * q;
}

// A label raster in label coordinates: s = arc length around the can from its front line
// (-kLabelHalfS..kLabelHalfS), z = position along the axis (kLabelZ0..kLabelZ1).
struct LabelRaster {
  double px_per_mm;
  cv::Mat albedo;    // CV_8UC1, 0..255
  cv::Mat coverage;  // CV_8UC1, 255 = label present

  cv::Point2d to_px(double s, double z) const {
    return {(s + kLabelHalfS) * px_per_mm, (z - kLabelZ0) * px_per_mm};
  }
  cv::Point to_fixed(double s, double z) const {  // for drawing with shift = 4
    const cv::Point2d p = to_px(s, z) * 16.0;
    return {static_cast<int>(std::lround(p.x)), static_cast<int>(std::lround(p.y))};
  }
};

float bilinear(const cv::Mat& m, cv::Point2d p) {
  const double x = std::clamp(p.x, 0.0, m.cols - 1.001);
  const double y = std::clamp(p.y, 0.0, m.rows - 1.001);
  const int ix = static_cast<int>(x), iy = static_cast<int>(y);
  const auto fx = static_cast<float>(x - ix), fy = static_cast<float>(y - iy);
  const auto* r0 = m.ptr<std::uint8_t>(iy);
  const auto* r1 = m.ptr<std::uint8_t>(iy + 1);
  const float a = r0[ix] + fx * (r0[ix + 1] - r0[ix]);
  const float b = r1[ix] + fx * (r1[ix + 1] - r1[ix]);
  return a + fy * (b - a);
}

// What a label looks like; the good design is fixed, wrong designs are drawn from a seed.
struct LabelDesign {
  int background = 205;
  struct Band {
    double z0, z1;
    int level;
  };
  std::vector<Band> bands;
  double disc_s = -17.0, disc_z = -15.0, disc_r = 13.0;
  int disc_level = 45, ring_level = 215;
  std::string mark = "K";
  std::string brand = "KOLA";
  double brand_s = 0.0, brand_z = 9.0, brand_h = 11.0;
  int brand_level = 30, font = cv::FONT_HERSHEY_DUPLEX;
  double wave_z = 22.0, wave_amp = 4.0, wave_period = 40.0, wave_phase = 0.0, wave_half = 2.5;
  int wave_level = 70;
  double blocks_z0 = 29.0, blocks_z1 = 37.0;
  int blocks_level = 100;
  std::uint64_t blocks_seed = 0x1abe1ULL;
};

LabelDesign good_design() {
  LabelDesign d;
  d.bands = {{kLabelZ0, kLabelZ0 + 7.0, 40},
             {kLabelZ0 + 8.5, kLabelZ0 + 9.7, 120},
             {kLabelZ1 - 8.0, kLabelZ1, 80},
             {kLabelZ1 - 10.0, kLabelZ1 - 9.2, 150}};
  return d;
}

LabelDesign wrong_design(std::uint64_t seed) {
  Rng rng(seed);
  LabelDesign d;
  d.background = rng.uniform_int(110, 225);
  const int nb = rng.uniform_int(1, 3);
  for (int i = 0; i < nb; ++i) {
    const double z0 = rng.uniform(kLabelZ0, kLabelZ1 - 12.0);
    d.bands.push_back({z0, z0 + rng.uniform(3.0, 12.0), rng.uniform_int(20, 240)});
  }
  d.disc_s = rng.uniform(-25.0, 25.0);
  d.disc_z = rng.uniform(-32.0, 30.0);
  d.disc_r = rng.uniform(7.0, 16.0);
  d.disc_level = rng.uniform_int(20, 240);
  d.ring_level = 255 - d.disc_level;
  const char* letters = "ABCDEFGHJLMNPRSTUVWXYZ";
  d.mark = std::string(1, letters[rng.uniform_int(0, 21)]);
  d.brand.clear();
  for (int i = rng.uniform_int(4, 6); i > 0; --i) d.brand += letters[rng.uniform_int(0, 21)];
  d.brand_s = rng.uniform(-8.0, 8.0);
  d.brand_z = rng.uniform(-20.0, 30.0);
  d.brand_h = rng.uniform(7.0, 13.0);
  d.brand_level = rng.uniform_int(0, 1) != 0 ? rng.uniform_int(10, 60) : rng.uniform_int(190, 250);
  const int fonts[] = {cv::FONT_HERSHEY_SIMPLEX, cv::FONT_HERSHEY_TRIPLEX,
                       cv::FONT_HERSHEY_COMPLEX};
  d.font = fonts[rng.uniform_int(0, 2)];
  d.wave_z = rng.uniform(-35.0, 40.0);
  d.wave_amp = rng.uniform(2.0, 8.0);
  d.wave_period = rng.uniform(25.0, 60.0);
  d.wave_phase = rng.uniform(0.0, 2.0 * kPi);
  d.wave_half = rng.uniform(1.5, 5.0);
  d.wave_level = rng.uniform_int(20, 240);
  d.blocks_z0 = rng.uniform(-40.0, 35.0);
  d.blocks_z1 = d.blocks_z0 + rng.uniform(4.0, 10.0);
  d.blocks_level = rng.uniform_int(20, 240);
  d.blocks_seed = rng.next();
  return d;
}

void draw_text_blocks(const LabelDesign& d, LabelRaster& lr) {
  Rng rng(d.blocks_seed);
  constexpr double kLineMm = 1.3, kGapMm = 1.0;
  for (double z = d.blocks_z0; z + kLineMm <= d.blocks_z1; z += kLineMm + kGapMm) {
    double s = -30.0 + rng.uniform(0.0, 3.0);
    while (s < 30.0) {
      const double word = rng.uniform(2.0, 7.0);
      cv::rectangle(lr.albedo, lr.to_fixed(s, z),
                    lr.to_fixed(std::min(s + word, 30.0), z + kLineMm), cv::Scalar(d.blocks_level),
                    cv::FILLED, cv::LINE_AA, 4);
      s += word + rng.uniform(1.0, 2.0);
    }
  }
}

void draw_design(const LabelDesign& d, LabelRaster& lr) {
  lr.albedo.setTo(cv::Scalar(d.background));
  for (const auto& b : d.bands) {
    cv::rectangle(lr.albedo, lr.to_fixed(-kLabelHalfS - 1, b.z0),
                  lr.to_fixed(kLabelHalfS + 1, b.z1), cv::Scalar(b.level), cv::FILLED, cv::LINE_AA,
                  4);
  }
  std::vector<cv::Point> wave;
  for (double s = -kLabelHalfS - 1; s <= kLabelHalfS + 1; s += 0.5) {
    wave.push_back(lr.to_fixed(
        s, d.wave_z + d.wave_amp * std::sin(2 * kPi * s / d.wave_period + d.wave_phase)));
  }
  cv::polylines(lr.albedo, wave, false, cv::Scalar(d.wave_level),
                static_cast<int>(std::lround(2 * d.wave_half * lr.px_per_mm)), cv::LINE_AA, 4);
  draw_text_blocks(d, lr);
  const cv::Point disc = lr.to_fixed(d.disc_s, d.disc_z);
  const auto r16 = [&](double mm) { return static_cast<int>(std::lround(mm * lr.px_per_mm * 16)); };
  cv::circle(lr.albedo, disc, r16(d.disc_r), cv::Scalar(d.disc_level), cv::FILLED, cv::LINE_AA, 4);
  cv::circle(lr.albedo, disc, r16(d.disc_r * 0.8), cv::Scalar(d.ring_level),
             std::max(1, static_cast<int>(std::lround(0.08 * d.disc_r * lr.px_per_mm))),
             cv::LINE_AA, 4);
  const auto put = [&](const std::string& text, double s, double z, double h_mm, int level,
                       int font) {
    const double scale = h_mm * lr.px_per_mm / 22.0;  // Hershey capitals are about 22 units tall
    const int thick = std::max(1, static_cast<int>(std::lround(h_mm * lr.px_per_mm / 7.0)));
    int base = 0;
    const cv::Size ts = cv::getTextSize(text, font, scale, thick, &base);
    const cv::Point2d c = lr.to_px(s, z);
    cv::putText(
        lr.albedo, text,
        cv::Point(static_cast<int>(c.x) - ts.width / 2, static_cast<int>(c.y) + ts.height / 2),
        font, scale, cv::Scalar(level), thick, cv::LINE_AA);
  };
  put(d.mark, d.disc_s, d.disc_z, d.disc_r, d.ring_level, d.font);
  put(d.brand, d.brand_s, d.brand_z, d.brand_h, d.brand_level, d.font);
}

LabelRaster make_raster(double px_per_mm) {
  LabelRaster lr;
  lr.px_per_mm =
      std::min(2.5 * px_per_mm, 16.0);  // finer than the sprite, coarser than its supersamples
  const cv::Size size(static_cast<int>(std::ceil(2 * kLabelHalfS * lr.px_per_mm)) + 2,
                      static_cast<int>(std::ceil((kLabelZ1 - kLabelZ0) * lr.px_per_mm)) + 2);
  lr.albedo = cv::Mat(size, CV_8UC1, cv::Scalar(0));
  lr.coverage = cv::Mat(size, CV_8UC1, cv::Scalar(255));
  return lr;
}

// Shifts a wrong design's brightness so its mean matches the good label's.
void match_mean(LabelRaster& lr, double target_mean) {
  for (int i = 0; i < 3; ++i) {
    const double m = cv::mean(lr.albedo)[0];
    lr.albedo.convertTo(lr.albedo, CV_8UC1, 1.0, target_mean - m);
  }
}

cv::Point2d label_to_local(double s, double z) {
  const double a = std::clamp(s / kRadius, -kPi / 2, kPi / 2);
  return {kRadius * std::sin(a), z};
}

struct CanDefect {
  Defect kind = Defect::none;
  cv::Point2d dent_center;  // part-local mm
  double dent_radius = 0.0;
  double dent_depth = 0.0;
  std::vector<cv::Point2d> outline;  // part-local mm, for the box
};

// A ragged strip torn from the label, starting at one of its edges.
void tear_label(LabelRaster& lr, Rng& rng, std::vector<cv::Point2d>& outline) {
  const bool from_top = rng.uniform() < 0.5;
  const cv::Point2d start(rng.uniform(-22.0, 22.0), from_top ? kLabelZ0 - 2.0 : kLabelZ1 + 2.0);
  const double ang = rng.uniform(-35.0, 35.0) * kPi / 180.0;
  const cv::Point2d dir(std::sin(ang), from_top ? std::cos(ang) : -std::cos(ang));
  const cv::Point2d perp(-dir.y, dir.x);
  const double len = rng.uniform(25.0, 40.0), width = rng.uniform(8.0, 14.0);
  const std::uint64_t s1 = rng.next(), s2 = rng.next();
  std::vector<cv::Point2d> mm;
  constexpr int kSteps = 40;
  for (int side = -1; side <= 1; side += 2) {
    for (int i = 0; i <= kSteps; ++i) {
      const double t =
          side < 0 ? static_cast<double>(i) / kSteps : static_cast<double>(kSteps - i) / kSteps;
      const double taper = 1.0 - 0.55 * t * t;
      const double ragged = 0.9 * value_noise_1d(t * 14.0, side < 0 ? s1 : s2) +
                            0.3 * value_noise_1d(t * 55.0, (side < 0 ? s1 : s2) ^ 7ULL);
      mm.push_back(start + dir * (t * len) + perp * (side * (0.5 * width * taper + ragged)));
    }
  }
  std::vector<cv::Point> poly;
  for (const auto& p : mm) poly.push_back(lr.to_fixed(p.x, p.y));
  // Torn paper shows a thin white fibre edge around the hole.
  cv::polylines(lr.albedo, poly, true, cv::Scalar(245),
                std::max(1, static_cast<int>(std::lround(1.0 * lr.px_per_mm))), cv::LINE_AA, 4);
  cv::fillPoly(lr.coverage, std::vector<std::vector<cv::Point>>{poly}, cv::Scalar(0), cv::LINE_AA,
               4);
  for (const auto& p : mm) {
    for (double ds : {-0.6, 0.6}) {
      const double z = std::clamp(p.y + ds, kLabelZ0, kLabelZ1);
      outline.push_back(label_to_local(p.x + ds, z));
    }
  }
}

void label_box_outline(std::vector<cv::Point2d>& outline) {
  for (double u : {-kRadius, kRadius}) {
    for (double v : {kLabelZ0, kLabelZ1}) outline.emplace_back(u, v);
  }
}

CanDefect make_defect(const PartLook& look, LabelRaster& lr) {
  CanDefect d;
  d.kind = look.defect;
  Rng rng(mix64(look.seed ^ 0xca7ULL));
  switch (look.defect) {
    case Defect::can_dent: {
      d.dent_radius = 0.5 * rng.uniform(10.0, 15.0);
      d.dent_depth = rng.uniform(2.2, 3.0);
      d.dent_center = {rng.uniform(-18.0, 18.0), rng.uniform(-40.0, 44.0)};
      for (double su : {-1.0, 1.0}) {
        for (double sv : {-1.0, 1.0}) {
          d.outline.push_back(d.dent_center + cv::Point2d(su, sv) * d.dent_radius);
        }
      }
      break;
    }
    case Defect::can_torn_label:
      tear_label(lr, rng, d.outline);
      break;
    case Defect::can_missing_label:
      lr.coverage.setTo(cv::Scalar(0));
      label_box_outline(d.outline);
      break;
    case Defect::can_wrong_label:
      label_box_outline(d.outline);
      break;
    default:
      break;
  }
  return d;
}

// Creased metal around a dent scatters the light away: a dark ring at about 70 % of its radius.
double dent_crease(const CanDefect& d, double u, double v) {
  const cv::Point2d p = cv::Point2d(u, v) - d.dent_center;
  const double r2 = p.dot(p);
  if (r2 >= d.dent_radius * d.dent_radius) return 1.0;
  const double t = (std::sqrt(r2) / d.dent_radius - 0.7) / 0.12;
  return 1.0 - 0.35 * std::exp(-t * t);
}

// Surface height change of a dent (negative: pressed in); returns its gradient.
cv::Point2d dent_gradient(const CanDefect& d, double u, double v) {
  const cv::Point2d p = cv::Point2d(u, v) - d.dent_center;
  const double r = std::hypot(p.x, p.y);
  if (r >= d.dent_radius || r < 1e-9) return {0.0, 0.0};
  const double dh_dr = 0.5 * d.dent_depth * kPi / d.dent_radius * std::sin(kPi * r / d.dent_radius);
  return p * (dh_dr / r);  // h = -depth (1 + cos(pi r / R)) / 2
}

double pow_int(double x, int n) {
  double r = 1.0;
  while (n > 0) {
    if (n & 1) r *= x;
    x *= x;
    n >>= 1;
  }
  return r;
}

struct Light {
  double lx, ly, lz;  // towards the light, world frame
  double hx, hy, hz;  // half vector between light and camera (straight above)
};

Light make_light() {
  const double n = std::sqrt(0.3 * 0.3 + 0.25 * 0.25 + 1.0);
  Light l{-0.3 / n, -0.25 / n, 1.0 / n, 0, 0, 0};
  const double hn = std::sqrt(l.lx * l.lx + l.ly * l.ly + (l.lz + 1) * (l.lz + 1));
  l.hx = l.lx / hn;
  l.hy = l.ly / hn;
  l.hz = (l.lz + 1) / hn;
  return l;
}

// The can's columns (constant u) and rows (constant v) in the part's own axis-aligned grid.
struct LocalGrid {
  double px_per_mm;  // supersamples per mm
  int cols, rows;
  double u(int i) const { return (i + 0.5 - 0.5 * cols) / px_per_mm; }
  double v(int j) const { return (j + 0.5 - 0.5 * rows) / px_per_mm; }
};

// The light and half vector expressed in the part's frame (the light is fixed in the world).
Light light_in_part_frame(const Pose& pose) {
  const Light w = make_light();
  Light l = w;
  l.lx = pose.cos_a * w.lx - pose.sin_a * w.ly;
  l.ly = pose.sin_a * w.lx + pose.cos_a * w.ly;
  l.hx = pose.cos_a * w.hx - pose.sin_a * w.hy;
  l.hy = pose.sin_a * w.hx + pose.cos_a * w.hy;
  return l;
}

// Per local column: where it lies on the label, and the drawn aluminium's streaks along the axis.
struct Columns {
  std::vector<double> label_x;
  std::vector<float> brushed;
};

Columns make_columns(const LocalGrid& grid, const LabelRaster& label, std::uint64_t seed) {
  Columns c{std::vector<double>(static_cast<std::size_t>(grid.cols)),
            std::vector<float>(static_cast<std::size_t>(grid.cols))};
  const std::uint64_t brush_seed = mix64(seed ^ 0xb125ULL);
  for (int i = 0; i < grid.cols; ++i) {
    const double s = kRadius * std::asin(std::clamp(grid.u(i) / kRadius, -1.0, 1.0));
    c.label_x[i] = label.to_px(s, 0.0).x;
    c.brushed[i] = static_cast<float>(1.0 + 0.05 * value_noise(s / 0.3, 0.5, brush_seed));
  }
  return c;
}

// Shades a region of the can upright in its own frame, where every row shares its silhouette
// width and every column its place on the label; the result is then turned into the sprite.
void shade_local(const LocalGrid& grid, cv::Rect region, const Columns& columns,
                 const LabelRaster& label, const CanDefect& defect, const Light& light, Canvas& c) {
  for (int j = region.y; j < region.y + region.height; ++j) {
    const double v = grid.v(j);
    double slope = 0.0;
    const double hw = half_width(v, slope);
    if (hw <= 0.0) continue;
    const bool on_label = v >= kLabelZ0 && v <= kLabelZ1;
    const double label_y = label.to_px(0.0, v).y;
    float* g = c.gray.ptr<float>(j - region.y) - region.x;
    float* a = c.coverage.ptr<float>(j - region.y) - region.x;
    for (int i = region.x; i < region.x + region.width; ++i) {
      const double u = grid.u(i);
      if (std::abs(u) >= hw) continue;
      const double xn = u / hw;
      const double zn = std::sqrt(1.0 - xn * xn);
      double nx = xn, ny = -slope, nz = zn;  // surface of revolution about the axis
      if (defect.kind == Defect::can_dent) {
        const cv::Point2d grad = dent_gradient(defect, u, v);
        nx -= grad.x * zn;
        ny -= grad.y * zn;
      }
      const double inv = 1.0 / std::sqrt(nx * nx + ny * ny + nz * nz);
      const double diffuse = std::max(0.0, (nx * light.lx + ny * light.ly + nz * light.lz) * inv);
      const double nh = std::max(0.0, (nx * light.hx + ny * light.hy + nz * light.hz) * inv);
      const double metal =
          255.0 * (0.30 * columns.brushed[i] * (0.25 + 0.75 * diffuse) + 0.85 * pow_int(nh, 24));
      double gray = metal;
      if (on_label) {
        const cv::Point2d lp(columns.label_x[i], label_y);
        const double cov = bilinear(label.coverage, lp) / 255.0;
        if (cov > 0.0) {
          const double albedo = bilinear(label.albedo, lp) / 255.0;
          const double printed =
              255.0 * (albedo * (0.18 + 0.62 * diffuse) + 0.28 * pow_int(nh, 48));
          gray = cov * printed + (1.0 - cov) * metal;
        }
      }
      if (defect.kind == Defect::can_dent) gray *= dent_crease(defect, u, v);
      g[i] = static_cast<float>(gray);
      a[i] = 1.0f;
    }
  }
}

// A zeroed size-by-type view of `pool`, which grows as needed and is reused: a can's bands would
// otherwise allocate (and the kernel zero) fresh megabytes for every band.
cv::Mat zeroed_view(cv::Mat& pool, cv::Size size) {
  if (pool.rows < size.height || pool.cols < size.width)
    pool.create(std::max(pool.rows, size.height), std::max(pool.cols, size.width), CV_32FC1);
  cv::Mat view = pool(cv::Rect(cv::Point(0, 0), size));
  view.setTo(0);
  return view;
}

// Sprite supersample (I, J) -> local grid sample (i, j), as an affine map.
// Sprite px -> mm from the centre -> part-local mm: u = c dx - s dy, v = s dx + c dy with
// dx = x0 + k I, dy = y0 + k J; then i = u r + cu, j = v r + cv.
cv::Matx23d local_from_sprite(const LocalGrid& grid, const Pose& pose) {
  const double k = 1.0 / (kSupersample * pose.px_per_mm);  // mm per sprite supersample
  const double x0 = (0.5 / kSupersample - 0.5 - pose.center_px.x) / pose.px_per_mm;
  const double y0 = (0.5 / kSupersample - 0.5 - pose.center_px.y) / pose.px_per_mm;
  const double r = grid.px_per_mm;
  const double cu = 0.5 * grid.cols - 0.5, cv0 = 0.5 * grid.rows - 0.5;
  return {r * pose.cos_a * k, -r * pose.sin_a * k, r * (pose.cos_a * x0 - pose.sin_a * y0) + cu,
          r * pose.sin_a * k, r * pose.cos_a * k,  r * (pose.sin_a * x0 + pose.cos_a * y0) + cv0};
}

// The local samples a band of sprite supersample rows [j0, j0 + rows) reads, with a margin.
cv::Rect band_source(const cv::Matx23d& m, int ss_width, int j0, int rows, const LocalGrid& grid) {
  double i_lo = 1e300, i_hi = -1e300, j_lo = 1e300, j_hi = -1e300;
  for (int x : {0, ss_width - 1}) {
    for (int y : {j0, j0 + rows - 1}) {
      const double i = m(0, 0) * x + m(0, 1) * y + m(0, 2);
      const double j = m(1, 0) * x + m(1, 1) * y + m(1, 2);
      i_lo = std::min(i_lo, i), i_hi = std::max(i_hi, i), j_lo = std::min(j_lo, j),
      j_hi = std::max(j_hi, j);
    }
  }
  const cv::Rect r(static_cast<int>(std::floor(i_lo)) - 2, static_cast<int>(std::floor(j_lo)) - 2,
                   static_cast<int>(std::ceil(i_hi - i_lo)) + 5,
                   static_cast<int>(std::ceil(j_hi - j_lo)) + 5);
  return r & cv::Rect(0, 0, grid.cols, grid.rows);
}

// Shades and turns the can band by band, so the working buffers stay small and are reused.
// The local gray is zero outside the silhouette, so it already is premultiplied by coverage.
void render_bands(const LocalGrid& grid, const Pose& pose, const Columns& columns,
                  const LabelRaster& label, const CanDefect& defect, Sprite& sprite) {
  constexpr int kBandRows = 16 * kSupersample;
  const cv::Matx23d m = local_from_sprite(grid, pose);
  const Light light = light_in_part_frame(pose);
  const int ss_w = sprite.gray.cols * kSupersample, ss_h = sprite.gray.rows * kSupersample;
  Canvas band_pool, local_pool;
  for (int j0 = 0; j0 < ss_h; j0 += kBandRows) {
    const int rows = std::min(kBandRows, ss_h - j0);
    Canvas band{zeroed_view(band_pool.gray, {ss_w, rows}), zeroed_view(band_pool.coverage, {ss_w, rows})};
    const cv::Rect src = band_source(m, ss_w, j0, rows, grid);
    if (!src.empty()) {
      Canvas local{zeroed_view(local_pool.gray, src.size()), zeroed_view(local_pool.coverage, src.size())};
      shade_local(grid, src, columns, label, defect, light, local);
      cv::Matx23d mb = m;
      mb(0, 2) += m(0, 1) * j0 - src.x;
      mb(1, 2) += m(1, 1) * j0 - src.y;
      cv::warpAffine(local.gray, band.gray, mb, band.gray.size(),
                     cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT, cv::Scalar(0));
      cv::warpAffine(local.coverage, band.coverage, mb, band.gray.size(),
                     cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT, cv::Scalar(0));
    }
    downsample_band(band, sprite, j0 / kSupersample);
  }
}

}  // namespace

Sprite render_can(const PartLook& look, double px_per_mm) {
  cv::Size size;
  const Pose pose = make_pose(px_per_mm, look.angle_deg, kRadius, kHalfLength, size);
  LabelRaster label = make_raster(px_per_mm);
  draw_design(good_design(), label);
  if (look.defect == Defect::can_wrong_label) {
    const double good_mean = cv::mean(label.albedo)[0];
    draw_design(wrong_design(mix64(look.seed ^ 0x3a0bULL)), label);
    match_mean(label, good_mean);
  }
  const CanDefect defect = make_defect(look, label);
  const double ss_per_mm = kSupersample * px_per_mm;
  const LocalGrid grid{ss_per_mm, 2 * static_cast<int>(std::ceil((kRadius + 1.0) * ss_per_mm)),
                       2 * static_cast<int>(std::ceil((kHalfLength + 1.0) * ss_per_mm))};
  Sprite sprite;
  sprite.gray.create(size, CV_8UC1);
  sprite.alpha.create(size, CV_8UC1);
  sprite.center_px = pose.center_px;
  render_bands(grid, pose, make_columns(grid, label, look.seed), label, defect, sprite);
  sprite.defect_box_px = box_of_points(pose, defect.outline, 1.0, size);
  return sprite;
}

}  // namespace cell::sim::detail
