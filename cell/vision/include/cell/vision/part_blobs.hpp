#pragma once
// From the detector's blobs to parts: the geometry that knows a part's size but nothing of the
// belt, the clock or the recipe's file. The loop gives the sizes in pixels from the recipe.
#include <vector>

#include "cell/vision/detector.hpp"

namespace cell::vision {

// What a part of a product may cover in the image.
struct PartSize {
  double along_px = 0.0;      // its nominal length along the belt (image x) at angle 0
  double across_px = 0.0;     // its nominal width across it (image y)
  double tolerance_px = 0.0;  // how much longer either side may be
  double angle_min_deg = -180.0, angle_max_deg = 180.0;  // the angles it may lie at
};

// The most a single part can cover: its box at its worst angle plus the tolerance, and the area
// of its box at the nominal size. All zero for a part of no size (then nothing is joined).
struct PartFootprint {
  double width_px = 0.0;   // along the belt (image x)
  double height_px = 0.0;  // across it (image y)
  double area_px = 0.0;
};

// The largest of along*|cos a| + across*|sin a| for a in [lo_deg, hi_deg]: the extent along x of
// an along-by-across box turned by a.
double widest_extent(double along, double across, double lo_deg, double hi_deg);

PartFootprint footprint_of(const PartSize& size);

// Joins the pieces of one part into one blob, in place: pieces whose joint box fits the footprint
// and whose pixels add up to no more than the part's box holds (two whole parts, each filling
// well over half its box, fail the second test).
void join_fragments(std::vector<Blob>& pieces, const PartFootprint& footprint);

// The centre, along one image axis, of a blob spanning pixels [lo, hi) of an image `limit` pixels
// long, for a part `expected_px` long (0: unknown). A blob cut by the image border shows only part
// of its part: its centre is placed from the edge in view, using the part's length.
double centre_along(int lo, int hi, int limit, double expected_px);

}  // namespace cell::vision
