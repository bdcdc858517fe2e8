// A part the detector sees as two pieces is still one part: one track, one inspection, one verdict.
// Here every can on the simulated line has a band of bare belt across its middle (as a wrong label
// whose print matches the belt has), so the detector boxes its two halves apart, each big enough to
// pass for a part. Before the cell joined such pieces, the second half started a track of its own
// that was never inspectable and left as a phantom not_inspected part, struck millimetres off.
#include <doctest/doctest.h>

#include <algorithm>
#include <vector>

#include "cell/line/cell_loop.hpp"
#include "cell/app/sim_report.hpp"
#include "cell/sim/line.hpp"
#include "cell/sim/twins.hpp"
#include "cell/vision/detector.hpp"
#include "recipes/library.hpp"

namespace {

using namespace cell;

// The simulated camera's frames with rows [row0, row0 + rows) replaced by the bare belt there (the
// same line rendered without parts), and a count of the frames the detector splits a part in.
class BandedCamera final : public camera::Camera {
 public:
  BandedCamera(sim::Line& line, sim::Line& bare, plc_io::Clock& clock, int row0, int rows)
      : inner_(line, clock), bare_(bare), row0_(row0), rows_(rows) {}
  std::string name() const override { return "banded-sim-camera"; }
  plc_io::IoStatus open() override { return inner_.open(); }
  void close() override { inner_.close(); }
  camera::CameraInfo info() const override { return inner_.info(); }
  plc_io::IoStatus grab(camera::Frame& out, plc_io::TimeNs timeout) override {
    const plc_io::IoStatus st = inner_.grab(out, timeout);
    if (!st.ok()) return st;
    bare_.render(out.exposure, belt_);
    belt_.rowRange(row0_, row0_ + rows_).copyTo(out.image.rowRange(row0_, row0_ + rows_));
    count_split(out.image);
    return st;
  }
  int split_frames() const { return split_frames_; }

 private:
  // Two boxes that share most of their extent along the belt: one part cut across.
  void count_split(const cv::Mat& image) {
    const auto blobs = detector_.detect(image);
    for (std::size_t i = 0; i < blobs.size(); ++i) {
      for (std::size_t j = i + 1; j < blobs.size(); ++j) {
        const cv::Rect& a = blobs[i].box_px;
        const cv::Rect& b = blobs[j].box_px;
        const int shared = std::min(a.x + a.width, b.x + b.width) - std::max(a.x, b.x);
        if (a.area() > 10000 && b.area() > 10000 && shared > std::min(a.width, b.width) / 2) {
          ++split_frames_;
          return;
        }
      }
    }
  }

  sim::SimCamera inner_;
  sim::Line& bare_;
  int row0_, rows_;
  cv::Mat belt_;
  vision::Detector detector_;
  int split_frames_ = 0;
};

}  // namespace

TEST_CASE("a can cut in two by a belt-coloured band is one part with one verdict") {
  sim::LineConfig lc;
  lc.product = sim::Product::can;
  lc.parts = 8;
  lc.defect_rate = 0.0;
  lc.belt_speed_mm_s = 400.0;
  lc.seed = 21;
  sim::Line line(lc);
  sim::LineConfig bare_config = lc;
  bare_config.parts = 0;
  sim::Line bare(bare_config);

  plc_io::VirtualClock clock;
  // Every can covers the view's middle rows wherever it sits across the belt: a 7 mm band there.
  BandedCamera camera(line, bare, clock, lc.height_px / 2 - 10, 20);
  sim::SimBelt belt(line);
  sim::SimRejectArm arm(line);
  REQUIRE(camera.open().ok());
  REQUIRE(arm.open().ok());

  // The cell as `cell run` sets it up for cans (sim_run.cpp).
  line::LoopConfig config;
  config.frame.px_per_mm = lc.px_per_mm;
  config.frame.axis_x_px = lc.width_px / 2.0;
  config.frame.axis_y_px = lc.height_px / 2.0;
  const double fov_x = sim::field_of_view_x_mm(lc);
  const double length = sim::nominal_size(lc.product).along_mm;
  config.tracker.view_exit_x_mm = fov_x / 2.0;
  config.tracker.gate_mm = std::max(5.0, 0.35 * length);
  config.inspect_from_x_mm = -(fov_x - length) / 4.0;
  config.reject.arm_x_mm = lc.arm_x_mm;
  config.reject.latency_ms = lc.arm_latency_ms;

  auto recipe = recipes::RecipeLibrary(CELL_SOURCE_DIR "/recipes/products").load_by_name("can330");
  REQUIRE(recipe.has_value());
  std::vector<line::PartEvent> events;
  line::CellLoop loop({camera, belt, arm, clock, nullptr}, line::Inspector(recipe.value(), config.frame), config,
                     [&](const line::PartEvent& e) { events.push_back(e); });
  while (loop.cycle()) {
  }
  loop.finish();
  const app::RunTable t = app::score_run(line, events, loop.counters());

  REQUIRE(camera.split_frames() > 0);  // the band does cut the cans in two
  CHECK(t.parts_on_belt == 8);
  CHECK(t.counters.parts == t.parts_on_belt);
  CHECK(t.duplicate_verdicts == 0);
  CHECK(t.never_judged == 0);
  // Each can was wholly in view: it was inspected, not let go as not_inspected.
  CHECK(t.counters.rejected_by_reason[static_cast<std::size_t>(line::Reason::not_inspected)] == 0);
  CHECK(t.strikes_on_wrong_part == 0);
  CHECK(t.rejected_not_struck == 0);
  CHECK(t.reject_error_max_mm < 1.0);
}
