// The 20 mm plastic spur gear, seen from the top: 18 involute teeth of module 1 (tip circle
// 20 mm, pitch 18 mm, root 15.5 mm), a 5 mm bore, a raised hub and a recessed web, bright
// plastic lit from the top left, slightly darker molded edges.
#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "render_detail.hpp"

namespace cell::sim::detail {
namespace {

constexpr int kTeeth = kGearTeeth;
constexpr double kModuleMm = 1.0;
constexpr double kPitchR = 0.5 * kModuleMm * kTeeth;   // 9.0
constexpr double kTipR = kPitchR + kModuleMm;          // 10.0
constexpr double kRootR = kPitchR - 1.25 * kModuleMm;  // 7.75
constexpr double kPressureAngle = 20.0 * kPi / 180.0;
constexpr double kFilletR = 0.38 * kModuleMm;
constexpr double kBoreR = 2.5;
constexpr double kPitchAngle = 2.0 * kPi / kTeeth;
constexpr double kEdgeShadeMm = 0.35;  // molded edges catch less light within this distance

double involute(double alpha) { return std::tan(alpha) - alpha; }

double wrap_angle(double a) { return a - 2.0 * kPi * std::floor((a + kPi) / (2.0 * kPi)); }

// Half the angular thickness of a tooth at radius r (involute flank above the base circle, a
// radial flank below it, a round fillet into the root circle).
double tooth_half_angle(double r) {
  static const double base_r = kPitchR * std::cos(kPressureAngle);
  const double at_base = kPi / (2.0 * kTeeth) + involute(kPressureAngle);
  double psi = r > base_r ? at_base - involute(std::acos(base_r / r)) : at_base;
  const double d = r - kRootR;
  if (d < kFilletR) {
    const double q = kFilletR - std::max(d, 0.0);
    psi += (kFilletR - std::sqrt(std::max(kFilletR * kFilletR - q * q, 0.0))) / r;
  }
  return psi;
}

bool gear_material(double r, double phi) {
  if (r > kTipR || r < kBoreR) return false;
  if (r <= kRootR) return true;
  const double rel = phi - std::round(phi / kPitchAngle) * kPitchAngle;
  return std::abs(rel) <= tooth_half_angle(r);
}

cv::Point2d polar(double r, double phi) { return {r * std::cos(phi), r * std::sin(phi)}; }

// The geometry of one defect in part-local millimetres, drawn from the part's seed.
struct GearDefect {
  Defect kind = Defect::none;
  double angle = 0.0;              // where on the gear (radians, part-local)
  double half_span = 0.0;          // short shot: half of the missing sector (radians)
  std::vector<cv::Point2d> crack;  // crack centre line, rim to inside
  std::uint64_t seed = 0;
  std::vector<cv::Point2d> outline;  // points bounding the defect, for its box
};

constexpr double kNotchWidthMm = 3.0;
constexpr double kNotchDepthMm = 2.0;  // below the root circle, into the solid rim
constexpr double kCrackLengthMm = 5.0;
// 0.6 mm: two pixels at the line's 3 px/mm. A 0.3 mm crack is one pixel there, at the
// resolution limit: a camera set up to find it would need about twice the scale.
constexpr double kCrackWidthMm = 0.6;
constexpr double kShortShotTaper = 0.12;  // radians over which the flow front rises to the tip
constexpr double kShortShotFrontR = kRootR - 1.0;

double short_shot_front_r(const GearDefect& d, double rel) {
  const double ragged = 0.45 * value_noise_1d(rel * 22.0, d.seed) +
                        0.15 * value_noise_1d(rel * 80.0, d.seed ^ 0xabcdULL);
  const double rise =
      smoothstep(d.half_span - kShortShotTaper, d.half_span + kShortShotTaper, std::abs(rel));
  return kShortShotFrontR + ragged + rise * (kTipR + 0.5 - kShortShotFrontR);
}

void sector_outline(std::vector<cv::Point2d>& out, double r0, double r1, double a0, double a1) {
  for (int i = 0; i <= 16; ++i) {
    const double a = a0 + (a1 - a0) * i / 16.0;
    out.push_back(polar(r0, a));
    out.push_back(polar(r1, a));
  }
}

GearDefect make_defect(const PartLook& look) {
  GearDefect d;
  d.kind = look.defect;
  d.seed = mix64(look.seed ^ 0x6ea2ULL);
  Rng rng(d.seed);
  switch (look.defect) {
    case Defect::gear_missing_tooth: {
      d.angle = rng.uniform_int(0, kTeeth - 1) * kPitchAngle;
      sector_outline(d.outline, kRootR, kTipR, d.angle - kPitchAngle / 2,
                     d.angle + kPitchAngle / 2);
      break;
    }
    case Defect::gear_notch: {
      d.angle = rng.uniform(0.0, 2.0 * kPi);
      const double a0 = kRootR - kNotchDepthMm;
      const double half = kNotchWidthMm / 2;
      const cv::Point2d er = polar(1.0, d.angle);
      const cv::Point2d et(-er.y, er.x);
      for (double a : {a0, kTipR}) {
        for (double b : {-half, half}) d.outline.push_back(er * a + et * b);
      }
      break;
    }
    case Defect::gear_crack: {
      d.angle = (rng.uniform_int(0, kTeeth - 1) + 0.5) * kPitchAngle;  // from a tooth gap
      const cv::Point2d er = polar(1.0, d.angle);
      const cv::Point2d et(-er.y, er.x);
      constexpr int kSegments = 12;
      for (int i = 0; i <= kSegments; ++i) {
        const double t = static_cast<double>(i) / kSegments;
        const double lateral = 0.35 * value_noise_1d(t * 4.0, d.seed) * t;
        const double r = kRootR + 0.3 - (kCrackLengthMm + 0.3) * t;
        d.crack.push_back(er * r + et * lateral);
      }
      for (const auto& p : d.crack) {
        for (double s : {-1.0, 1.0}) d.outline.push_back(p + (er + et) * (s * kCrackWidthMm));
      }
      break;
    }
    case Defect::gear_short_shot: {
      d.angle = rng.uniform(0.0, 2.0 * kPi);
      d.half_span = kPi * rng.uniform(0.2, 0.4);  // 20..40 % of the circumference
      const double reach = d.half_span + kShortShotTaper;
      sector_outline(d.outline, kShortShotFrontR - 0.7, kTipR, d.angle - reach, d.angle + reach);
      break;
    }
    default:
      break;
  }
  return d;
}

bool removed_by(const GearDefect& d, double u, double v, double r, double phi) {
  switch (d.kind) {
    case Defect::gear_missing_tooth:
      return r > kRootR && std::abs(wrap_angle(phi - d.angle)) < kPitchAngle / 2;
    case Defect::gear_notch: {
      const double a = u * std::cos(d.angle) + v * std::sin(d.angle);
      const double b = -u * std::sin(d.angle) + v * std::cos(d.angle);
      return std::abs(b) < kNotchWidthMm / 2 && a > kRootR - kNotchDepthMm;
    }
    case Defect::gear_short_shot: {
      const double rel = wrap_angle(phi - d.angle);
      if (std::abs(rel) > d.half_span + kShortShotTaper) return false;
      return r > short_shot_front_r(d, rel);
    }
    default:
      return false;
  }
}

double segment_distance(cv::Point2d p, cv::Point2d a, cv::Point2d b, double& t) {
  const cv::Point2d ab = b - a;
  t = std::clamp((p - a).dot(ab) / ab.dot(ab), 0.0, 1.0);
  const cv::Point2d q = a + ab * t;
  return std::sqrt((p - q).dot(p - q));
}

// 1 away from the crack, dark on its centre line; the crack narrows towards its inner end.
double crack_factor(const GearDefect& d, double u, double v) {
  const cv::Point2d p(u, v);
  double best = 1.0;
  const auto n = d.crack.size();
  for (std::size_t i = 0; i + 1 < n; ++i) {
    double t = 0.0;
    const double dist = segment_distance(p, d.crack[i], d.crack[i + 1], t);
    const double along = (static_cast<double>(i) + t) / static_cast<double>(n - 1);
    const double half_w = 0.5 * kCrackWidthMm * (1.0 - 0.6 * along);
    if (dist < half_w) best = std::min(best, 0.3);
  }
  return best;
}

// Plastic brightness on the top face: hub, web and rim at slightly different heights; the walls
// between them lit or shaded depending on which way they face the light.
double plastic_gray(double r, double wx, double wy, double u, double v, std::uint64_t seed) {
  const double to_light_x = -std::sqrt(0.5), to_light_y = -std::sqrt(0.5);
  const double erx = r > 1e-9 ? wx / r : 0.0, ery = r > 1e-9 ? wy / r : 0.0;
  const double facing_out = erx * to_light_x + ery * to_light_y;
  double g = 200.0;
  if (r < 2.8) {
    g = 172.0 - 30.0 * facing_out;  // bore chamfer faces the axis
  } else if (r < 4.0) {
    g = 212.0;  // hub
  } else if (r < 4.4) {
    g = 186.0 + 26.0 * facing_out;  // hub wall down to the web
  } else if (r < 5.8) {
    g = 186.0;  // web
  } else if (r < 6.2) {
    g = 186.0 - 26.0 * facing_out;  // rim wall up from the web
  }
  const double gradient = 8.0 * (wx * to_light_x + wy * to_light_y) / kTipR;
  const double grain = 1.2 * value_noise(u / 0.25, v / 0.25, seed);
  return g + gradient + grain;
}

void shade_edges(Canvas& c, double px_per_mm) {
  cv::Mat mask;
  cv::compare(c.coverage, 0.5, mask, cv::CMP_GT);
  cv::Mat dist;
  cv::distanceTransform(mask, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  const double px_per_mm_ss = px_per_mm * kSupersample;
  for (int y = 0; y < c.gray.rows; ++y) {
    const float* d = dist.ptr<float>(y);
    float* g = c.gray.ptr<float>(y);
    for (int x = 0; x < c.gray.cols; ++x) {
      const double d_mm = d[x] / px_per_mm_ss;
      if (d_mm < kEdgeShadeMm) {
        const double k = 1.0 - d_mm / kEdgeShadeMm;
        g[x] = static_cast<float>(g[x] * (1.0 - 0.22 * k * k));
      }
    }
  }
}

}  // namespace

Sprite render_gear(const PartLook& look, double px_per_mm) {
  cv::Size size;
  const Pose pose = make_pose(px_per_mm, look.angle_deg, kTipR, kTipR, size, true);
  const GearDefect defect = make_defect(look);
  const std::uint64_t grain_seed = mix64(look.seed ^ 0x9a1aULL);
  Canvas canvas = supersample(pose, size, [&](double u, double v, double wx, double wy) {
    Sample s;
    const double r = std::sqrt(u * u + v * v);
    if (r > kTipR || r < kBoreR) return s;
    const double phi = std::atan2(v, u);
    if (!gear_material(r, phi) || removed_by(defect, u, v, r, phi)) return s;
    double g = plastic_gray(r, wx, wy, u, v, grain_seed);
    if (defect.kind == Defect::gear_crack) g *= crack_factor(defect, u, v);
    s.gray = static_cast<float>(g);
    s.coverage = 1.0f;
    return s;
  });
  shade_edges(canvas, px_per_mm);
  Sprite sprite = downsample(canvas, pose.center_px);
  // Edge shading reaches kEdgeShadeMm past a removed outline: the box includes it.
  sprite.defect_box_px = box_of_points(pose, defect.outline, 1.0 + kEdgeShadeMm * px_per_mm, size);
  return sprite;
}

}  // namespace cell::sim::detail
