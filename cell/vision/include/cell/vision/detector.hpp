#pragma once
// Moving-part detector after seed 000 (frame difference, 2x2 down-sampling, adaptive threshold from
// the frame's maximum gray level, 3x3 shake filter, iterative row/column projection to box each
// object), bettered with a belt background that adapts where no part is, so a textured, moving belt
// under drifting light is not mistaken for a part. Pure: frames in, boxes out; no I/O, no clock.
#include <vector>

#include <opencv2/core.hpp>

namespace cell::vision {

enum class DifferenceReference {
  background,      // |frame - adaptive belt background| (default: a part is seen whole)
  previous_frame,  // |frame - previous frame|, the seed's method (sees only what moved)
};

struct DetectorParams {
  DifferenceReference reference = DifferenceReference::background;
  // Adaptive threshold (seed 000, Fig. 2): Imax >= d_max -> th_max; Imax <= d_min -> th_min;
  // linear in between. Imax is the maximum gray level of the down-sampled frame.
  int th_min = 5;
  int th_max = 20;
  int d_min = 20;
  int d_max = 128;
  bool shake_filter = true;        // clear a set pixel with fewer than 2 of its 8 neighbours set
  int close_px = 2;                // close gaps up to this many down-sampled pixels inside a part
  int min_area_px = 12;            // smallest box area kept, in down-sampled pixels
  int min_component_px = 24;       // connected groups smaller than this are dust, not part
  double background_rate = 0.05;   // per-frame adaptation of the background where no part is
  double max_lighting_step = 0.02; // largest lighting change followed in one frame (fraction)
  int max_projection_depth = 16;   // bound on the iterative projection's recursion
  int merge_gap_px = 4;            // projection gaps narrower than this (down-sampled px) join
};

struct Blob {
  cv::Rect box_px;           // in full-resolution image pixels
  int area_px = 0;           // set pixels inside the box, full-resolution estimate
  bool touches_edge = false; // the box touches the image border: the part is not wholly in view
};

// The threshold the seed derives from the frame's maximum gray level.
int adaptive_threshold(const DetectorParams& p, int max_gray);

// 3x3 shake filter on a 0/1 mask: a set pixel with fewer than 2 set neighbours is cleared.
void shake_filter(const cv::Mat& mask01, cv::Mat& out01);

// Iterative column/row projection: splits a 0/1 mask into the boxes of its separated objects.
// Gaps narrower than `merge_gap` empty columns or rows do not separate objects.
std::vector<cv::Rect> projection_boxes(const cv::Mat& mask01, int max_depth = 16, int merge_gap = 1);

namespace detail {
// The detector's fused passes, public for their reference tests (tests/unit/test_detector.cpp).
void shake_filter(const cv::Mat& mask01, cv::Mat& padded, cv::Mat& out01);  // padded: scratch
void difference_mask(const cv::Mat& small, const cv::Mat& reference, int threshold, cv::Mat& out01);

// Closing by a square of side 2 radius + 1, as cv::morphologyEx(MORPH_CLOSE) with MORPH_RECT and
// its default border; `s` holds the intermediate images, kept by the detector.
struct CloseScratch {
  cv::Mat padded, rows, dilated;
  std::vector<bool> row_set;  // per row of the pass's input: anything set
};
void close_square(const cv::Mat& mask01, int radius, CloseScratch& s, cv::Mat& out01);

// One horizontal run of set pixels in a mask row [begin, end), and the labelling's scratch, kept by
// the detector so that a frame allocates nothing.
struct MaskRun {
  int begin;
  int end;
};
struct ComponentScratch {
  std::vector<MaskRun> runs;
  std::vector<int> row_start;  // runs of row y: [row_start[y], row_start[y + 1])
  std::vector<int> parent;     // union-find over runs
  std::vector<int> area_px;    // per root run: the group's set pixels
};

// Clears the 8-connected groups of a 0/1 mask smaller than `min_px`, the groups
// cv::connectedComponentsWithStats finds. It labels runs, not pixels, and skips empty belt eight
// bytes at a time: a frame's mask is mostly empty, and OpenCV's labelling writes a label per pixel.
void drop_small_components(cv::Mat& mask01, int min_px, ComponentScratch& scratch);
}  // namespace detail

class Detector {
 public:
  explicit Detector(DetectorParams params = {});

  // Detects the parts in one CV_8UC1 frame. The first frame only initialises the reference.
  std::vector<Blob> detect(const cv::Mat& frame);

  // The binary mask of the last frame (down-sampled, 0/1), for display and tests.
  const cv::Mat& last_mask() const { return mask_; }
  int last_threshold() const { return last_threshold_; }
  void reset();
  // The frames since the last one were not shown to it (the camera looked elsewhere, e.g. a camera
  // on a pan/tilt head away from home): the light may have changed by more than one frame's step.
  // The next frame first rescales the background to its own light, in one unbounded step, before
  // it is differenced; the background learns nothing else from the gap.
  void resume_after_gap() { relight_ = true; }
  // Detects the parts in a frame of a view the belt background was not learnt in (the camera on a
  // head away from home): the same steps, differenced against the frame's own belt level (its
  // median gray) instead of the background, which it leaves untouched. A textured belt's grain
  // must stay within the threshold, as on the simulated line's belt (+-6 levels).
  std::vector<Blob> detect_against_belt_level(const cv::Mat& frame);

 private:
  std::vector<cv::Rect> boxes_against(const cv::Mat& reference);
  std::vector<Blob> blobs_of(const std::vector<cv::Rect>& boxes) const;
  void mark_occupied(const std::vector<cv::Rect>& boxes);
  float lighting_scale(const cv::Mat& small, bool bounded = true) const;
  void update_reference(const cv::Mat& small);

  DetectorParams params_;
  cv::Mat reference_;  // CV_32F, down-sampled
  cv::Mat level_reference_;  // CV_32F: detect_against_belt_level()'s flat belt
  // Per-frame images, kept so that a frame allocates nothing once the size is known.
  cv::Mat small_, raw_, padded_, filtered_, mask_;
  detail::CloseScratch close_;
  detail::ComponentScratch components_;
  cv::Mat occupied_;  // 0/1: inside a part's box last frame
  int last_threshold_ = 0;
  bool relight_ = false;  // resume_after_gap(): rescale the background before the next difference
};

}  // namespace cell::vision
