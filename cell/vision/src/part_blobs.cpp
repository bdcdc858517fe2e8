#include "cell/vision/part_blobs.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>

#include <opencv2/core.hpp>

namespace cell::vision {

// Within each quadrant the extent is a shifted cosine, so its maximum is at an end of the range
// or where tan a = across / along.
double widest_extent(double along, double across, double lo_deg, double hi_deg) {
  auto extent = [&](double a_deg) {
    const double a = a_deg * CV_PI / 180.0;
    return along * std::abs(std::cos(a)) + across * std::abs(std::sin(a));
  };
  const double peak = std::atan2(across, along) * 180.0 / CV_PI;
  double best = std::max(extent(lo_deg), extent(hi_deg));
  for (const double a : {peak, -peak, 180.0 - peak, peak - 180.0}) {
    if (a > lo_deg && a < hi_deg) best = std::max(best, extent(a));
  }
  return best;
}

PartFootprint footprint_of(const PartSize& s) {
  PartFootprint f;
  if (s.along_px <= 0 || s.across_px <= 0) return f;
  const double lo = std::max(s.angle_min_deg, -180.0), hi = std::min(s.angle_max_deg, 180.0);
  f.width_px = widest_extent(s.along_px, s.across_px, lo, hi) + s.tolerance_px;
  f.height_px = widest_extent(s.across_px, s.along_px, lo, hi) + s.tolerance_px;
  f.area_px = s.along_px * s.across_px;
  return f;
}

// The detector knows nothing of parts: a part whose print matches the belt in a band across it (a
// wrong label) can come out as two boxes. A piece big enough to pass for a part would start a
// track of its own that is never inspectable and leaves as a phantom part; a smaller piece is
// dropped, and what is left of the part is a fragment that is never inspectable either.
void join_fragments(std::vector<Blob>& pieces, const PartFootprint& f) {
  if (f.area_px <= 0) return;
  for (bool again = true; again;) {
    again = false;
    for (std::size_t i = 0; i < pieces.size() && !again; ++i) {
      for (std::size_t j = i + 1; j < pieces.size() && !again; ++j) {
        const cv::Rect box = pieces[i].box_px | pieces[j].box_px;
        if (box.width > f.width_px || box.height > f.height_px || pieces[i].area_px + pieces[j].area_px > f.area_px)
          continue;
        pieces[i].box_px = box;
        pieces[i].area_px += pieces[j].area_px;
        pieces[i].touches_edge = pieces[i].touches_edge || pieces[j].touches_edge;
        pieces.erase(pieces.begin() + static_cast<std::ptrdiff_t>(j));
        again = true;
      }
    }
  }
}

double centre_along(int lo, int hi, int limit, double expected_px) {
  const double centre = (lo + hi - 1) / 2.0;
  if (expected_px <= 0) return centre;
  if (lo <= 0 && hi < limit) return hi - 1 - (expected_px - 1) / 2.0;
  if (hi >= limit && lo > 0) return lo + (expected_px - 1) / 2.0;
  return centre;
}

}  // namespace cell::vision
