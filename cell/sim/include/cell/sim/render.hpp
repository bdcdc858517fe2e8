#pragma once
// The simulated camera's picture of the belt: a textured rubber belt, parts rendered procedurally
// (a 20 mm plastic spur gear seen from the top, a beverage can lying across the belt seen from the
// side), each with optional defects of known size, and the optics that turn the scene into a mono8
// frame (lighting gain, horizontal motion blur, Gaussian sensor noise).
//
// Everything here is pure: no I/O, no clock, no threads, no global state. The same arguments give
// bit-identical images. Coordinates follow OpenCV: x to the right (the belt moves to +x), y down,
// pixel centres at integer coordinates. Angles are degrees, positive = counter-clockwise as seen in
// the image (the convention of cv::getRotationMatrix2D).
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace cell::sim {

enum class Product { can, gear };

// The gear: 18 involute teeth, module 1 mm (tip circle 20 mm, root circle 15.5 mm), a 5 mm bore.
// The can: 66 mm diameter, 115 mm long, label from 47 mm before to 50 mm after its centre.
// Defect names: to_string gives the enumerator's name ("none", "gear_notch", "can_dent", ...).
// Every defect sits at a place drawn from PartLook::seed; its box is returned in the sprite.
enum class Defect {
  none,
  gear_missing_tooth,  // one tooth gone down to the root circle (about 3.3 mm^2 of plastic)
  gear_notch,          // a bite 3 mm wide (tangential) reaching 2 mm below the root circle: 6 mm^2
                       // of solid rim plus the tooth material above it (about 9.3 mm^2 in all);
                       // the belt shows through
  gear_crack,          // a dark line 0.6 mm wide (narrowing inward), 5 mm long, from a tooth gap
                       // radially inward; nothing falls out (alpha unchanged)
  gear_short_shot,     // a sector of 72-144 degrees (20-40 % of the teeth) not filled beyond a
                       // ragged flow front about 1 mm inside the root circle
  can_dent,            // a pressed-in spot 10-15 mm across: shading dark on one side, bright on the
                       // other, the highlight bent (alpha unchanged)
  can_torn_label,      // a ragged strip 8-14 mm wide, 25-40 mm long torn from a label edge, bare
                       // aluminium beneath, a thin white paper edge around it
  can_missing_label,   // the whole label gone, bare aluminium (box = the label's area)
  can_wrong_label,     // another design drawn from the seed, mean brightness matched to the good
                       // label's (box = the label's area)
};

const char* to_string(Product product);
const char* to_string(Defect defect);
// True when the defect belongs to the product (Defect::none belongs to both).
bool defect_applies(Product product, Defect defect);

struct PartLook {
  Product product = Product::gear;
  Defect defect = Defect::none;
  double angle_deg = 0.0;  // rotation of the part on the belt
  std::uint64_t seed = 0;  // where the defect sits, its ragged edges, the wrong label's design
};

// A part rendered once, alpha-blended into every frame it appears in.
struct Sprite {
  cv::Mat gray;            // CV_8UC1: the part's intensity where alpha > 0 (not premultiplied)
  cv::Mat alpha;           // CV_8UC1: coverage 0..255, 0 = belt shows through; outer 1 px ring is 0
  cv::Point2d center_px;   // the part's centre (gear axis, can centre) inside the sprite
  cv::Rect defect_box_px;  // bounding box of the defect inside the sprite; empty when none
};

// Renders at 4x supersampling and area-averages down (premultiplied). Same look and px_per_mm give
// the same sprite bit for bit; the same seed with and without a defect gives the same part, so the
// pair differs only inside defect_box_px. Costs about 3 ms (gear) and 30-45 ms (can) of CPU at 3
// px/mm: render once per part, reuse every frame. Throws std::invalid_argument when the defect does
// not belong to the product or px_per_mm is not in (0, kMaxPxPerMm].
inline constexpr double kMaxPxPerMm = 12.0;
Sprite render_part(const PartLook& look, double px_per_mm);

struct PartSizeMm {
  double along_mm;   // extent along the belt (x) at angle 0
  double across_mm;  // extent across the belt (y) at angle 0
};
PartSizeMm nominal_size(Product product);  // gear 20 x 20, can 66 x 115
// The gear looks the same turned by 360 / kGearTeeth degrees (a matcher need search no wider).
inline constexpr int kGearTeeth = 18;

// The belt surface: dark rubber (mean gray ~45) with a fine grain (within about +-6 levels after
// 2x2 averaging), faint wear streaks along the belt and sparse dust specks. Periodic in x.
class BeltTexture {
 public:
  static constexpr int kPeriodPx = 4096;

  BeltTexture(std::uint64_t seed, double px_per_mm, int height_px);

  // The belt as seen after it moved offset_px towards +x: render(o + d) shifted left by d equals
  // render(o). Fractional offsets interpolate linearly. out is (re)allocated to
  // height_px x width_px, CV_8UC1.
  void render(double offset_px, int width_px, cv::Mat& out) const;

  int height_px() const { return height_px_; }
  int period_px() const { return kPeriodPx; }

  // Gray levels of the belt rows [first_row, first_row + rows) at offset_px, as floats (what
  // compose_frame starts from).
  void render_levels(double offset_px, int width_px, int rows, cv::Mat& out_f32, int first_row = 0) const;

 private:
  int height_px_;
  cv::Mat levels_;  // CV_32FC1, height_px x (kPeriodPx + 1): the last column repeats the first
};

struct PlacedSprite {
  const Sprite* sprite;            // not owned; must outlive the compose_frame call
  cv::Point2d center_in_frame_px;  // where the sprite's center_px lands in the frame (subpixel)
};

struct Optics {
  double gain = 1.0;            // lighting: multiplies the whole scene (the line varies it +-30 %)
  double noise_sigma = 2.0;     // Gaussian sensor noise, gray levels
  double motion_blur_px = 0.0;  // length of a horizontal box blur (the belt direction), <= 1: none
  std::uint64_t noise_seed = 0;
};

// Belt at belt_offset_px, then each sprite blended at its subpixel centre (bilinear on the
// premultiplied sprite; parts partly or wholly outside the frame are clipped), then gain, motion
// blur along x, noise (Gaussian from a table, tails end at 3.5 sigma; a pixel's noise depends only
// on noise_seed and its place), rounding half to even and saturation to 8 bits. frame must be
// pre-sized CV_8UC1 with at most belt.height_px() rows. About 0.6-0.8 ms of CPU for 640x480 with
// six parts (single thread; the motion blur's filter may use OpenCV's threads).
// `first_row`: the frame shows the belt's rows from this one (a part of a wider belt's texture).
void compose_frame(const BeltTexture& belt, double belt_offset_px,
                   const std::vector<PlacedSprite>& sprites, const Optics& optics, cv::Mat& frame, int first_row = 0);

}  // namespace cell::sim
