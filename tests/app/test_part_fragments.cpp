// A part the detector sees as two pieces is still one part: one track, one inspection, one verdict.
// Here every can on the simulated line has a band of bare belt across its middle (as a wrong label
// whose print matches the belt has), so the detector boxes its two halves apart, each big enough to
// pass for a part. Before the cell joined such pieces, the second half started a track of its own
// that was never inspectable and left as a phantom not_inspected part, struck millimetres off.
#include <doctest/doctest.h>

#include <algorithm>
#include <vector>

#include <memory>

#include "cell/app/sim_run.hpp"
#include "cell/sim/line.hpp"
#include "cell/vision/detector.hpp"

namespace {

using namespace cell;

// The camera's frames with rows [row0, row0 + rows) replaced by the bare belt there (the same line
// rendered without parts), and a count of the frames the detector splits a part in.
class BandedCamera final : public camera::Camera {
 public:
  BandedCamera(std::unique_ptr<camera::Camera> inner, const sim::LineConfig& line, int row0, int rows, int* split_frames)
      : inner_(std::move(inner)), bare_(bare_config(line)), row0_(row0), rows_(rows), split_frames_(split_frames) {}
  std::string name() const override { return "banded-" + inner_->name(); }
  plc_io::IoStatus open() override { return inner_->open(); }
  void close() override { inner_->close(); }
  camera::CameraInfo info() const override { return inner_->info(); }
  plc_io::IoStatus grab(camera::Frame& out, plc_io::TimeNs timeout) override {
    const plc_io::IoStatus st = inner_->grab(out, timeout);
    if (!st.ok()) return st;
    bare_.render(out.exposure, belt_);
    belt_.rowRange(row0_, row0_ + rows_).copyTo(out.image.rowRange(row0_, row0_ + rows_));
    count_split(out.image);
    return st;
  }

 private:
  static sim::LineConfig bare_config(sim::LineConfig c) {
    c.parts = 0;
    return c;
  }
  // Two boxes that share most of their extent along the belt: one part cut across.
  void count_split(const cv::Mat& image) {
    const auto blobs = detector_.detect(image);
    for (std::size_t i = 0; i < blobs.size(); ++i) {
      for (std::size_t j = i + 1; j < blobs.size(); ++j) {
        const cv::Rect& a = blobs[i].box_px;
        const cv::Rect& b = blobs[j].box_px;
        const int shared = std::min(a.x + a.width, b.x + b.width) - std::max(a.x, b.x);
        if (a.area() > 10000 && b.area() > 10000 && shared > std::min(a.width, b.width) / 2) {
          ++*split_frames_;
          return;
        }
      }
    }
  }

  std::unique_ptr<camera::Camera> inner_;
  sim::Line bare_;
  int row0_, rows_;
  int* split_frames_;
  cv::Mat belt_;
  vision::Detector detector_;
};

}  // namespace

TEST_CASE("a can cut in two by a belt-coloured band is one part with one verdict") {
  // The cell as `cell run` sets it up for cans, through the composition root; only the camera's
  // frames carry the band.
  app::SimRunOptions o;
  o.product = "can";
  o.parts = 8;
  o.defect_rate = 0.0;
  o.speed_mm_s = 400.0;
  o.seed = 21;
  o.recipes_dir = CELL_SOURCE_DIR "/recipes/products";
  int split_frames = 0;
  o.wrap_camera = [&](std::unique_ptr<camera::Camera> inner, const sim::Line* line) -> std::unique_ptr<camera::Camera> {
    REQUIRE(line != nullptr);
    // Every can covers the view's middle rows wherever it sits across the belt: a 7 mm band there.
    const int middle = line->config().height_px / 2;
    return std::make_unique<BandedCamera>(std::move(inner), line->config(), middle - 10, 20, &split_frames);
  };
  const auto r = app::run_simulated_line(o, false);
  REQUIRE(r.tables.size() == 1);
  const line::RunTable& t = r.tables[0];

  REQUIRE(split_frames > 0);  // the band does cut the cans in two
  CHECK(t.truth->parts_on_belt == 8);
  CHECK(t.counters.parts == t.truth->parts_on_belt);
  CHECK(t.truth->duplicate_verdicts == 0);
  CHECK(t.truth->never_judged == 0);
  // Each can was wholly in view: it was inspected, not let go as not_inspected.
  CHECK(t.counters.rejected_by_reason[static_cast<std::size_t>(line::Reason::not_inspected)] == 0);
  CHECK(t.arm->strikes_on_wrong_part == 0);
  CHECK(t.arm->rejected_not_struck == 0);
  CHECK(t.arm->error_max_mm < 1.0);
}
