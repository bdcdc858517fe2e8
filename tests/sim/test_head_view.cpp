// The simulated head camera's view is rendered from the head's pose: the cell's own detector, run
// on the frames of a camera on the simulated head, finds a gear where the head geometry at that
// pose projects the gear's true centre, and at the image centre when the head is aimed at it.
#include <doctest/doctest.h>

#include <cmath>
#include <optional>
#include <vector>

#include "calibration/head_geometry.hpp"
#include "cell/sim/line.hpp"
#include "cell/sim/sim_head.hpp"
#include "cell/vision/detector.hpp"

namespace {

calibration::HeadGeometry geometry() { return calibration::down_looking_head(1200, 1200, 320, 240, 440, 40); }

struct Seen {
  cv::Point2d expected_px;  // the gear's true centre through the geometry at the head's pose
  std::optional<cv::Point2d> found_px;  // the centre of the detector's nearest box
};

// The head held at the pose that centres belt point (x_mm, part's y) + aim_offset_mm when the
// part's centre is at x_mm; the detector sees the frames up to then, the belt and part moving.
Seen look(double x_mm, double aim_offset_x_mm, double aim_offset_y_mm) {
  cell::sim::LineConfig lc;
  lc.product = cell::sim::Product::gear;
  lc.parts = 3;
  lc.defect_rate = 0.0;
  lc.belt_speed_mm_s = 40.0;
  lc.seed = 5;
  cell::sim::Line line(lc);
  const calibration::HeadModel model(geometry());
  const cell::sim::TruthPart& part = line.truth().front();
  const double travel = x_mm - part.u_mm;
  const auto aim = model.aim_at({x_mm + aim_offset_x_mm, part.y_mm + aim_offset_y_mm}, {0.0, 0.0});
  REQUIRE(aim.has_value());
  cell::sim::SimHeadConfig hc;
  hc.start = {aim->pan_deg, aim->tilt_deg};
  REQUIRE(hc.limits.contains(hc.start));
  cell::sim::SimPanTiltHead head(hc, geometry());
  REQUIRE(head.open().ok());
  cell::vision::Detector detector;
  std::vector<cell::vision::Blob> blobs;
  cv::Mat frame;
  const double period_s = 0.1;
  const double t_end = travel / lc.belt_speed_mm_s;
  for (int k = 40; k >= 0; --k) {
    const auto t = plc_io::ns_from_s(t_end - k * period_s);
    line.render_view(t, head.image_from_belt(t), frame);
    blobs = detector.detect(frame);
  }
  Seen s;
  const auto px = model.to_pixel(model.pose(aim->pan_deg, aim->tilt_deg), {x_mm, part.y_mm});
  REQUIRE(px.has_value());
  s.expected_px = *px;
  double best = 1e9;
  for (const auto& b : blobs) {
    const cv::Point2d c(b.box_px.x + b.box_px.width / 2.0, b.box_px.y + b.box_px.height / 2.0);
    const double d = std::hypot(c.x - px->x, c.y - px->y);
    if (!b.touches_edge && d < best) best = d, s.found_px = c;
  }
  return s;
}

}  // namespace

TEST_CASE("the detector finds the followed gear in the head camera's view where the head's pose projects it") {
  struct Case {
    double x_mm, off_x_mm, off_y_mm;
  };
  // Aimed at the gear (downstream, and far downstream: panned and tilted), then off it by tens of mm.
  for (const Case c : {Case{120, 0, 0}, Case{260, 0, 0}, Case{180, 30, 0}, Case{180, -25, 20}}) {
    const Seen s = look(c.x_mm, c.off_x_mm, c.off_y_mm);
    INFO("gear at x " << c.x_mm << " mm, aim off by " << c.off_x_mm << ", " << c.off_y_mm << " mm: expected at "
                      << s.expected_px.x << ", " << s.expected_px.y);
    REQUIRE(s.found_px.has_value());
    INFO("found at " << s.found_px->x << ", " << s.found_px->y);
    CHECK(std::hypot(s.found_px->x - s.expected_px.x, s.found_px->y - s.expected_px.y) <= 4.0);
    const double off_centre_px = std::hypot(s.expected_px.x - 320.0, s.expected_px.y - 240.0);
    if (c.off_x_mm == 0 && c.off_y_mm == 0) {
      CHECK(off_centre_px < 1.0);  // aimed at it: centred
    } else {
      CHECK(off_centre_px > 50.0);  // the view follows the pose, not the part
    }
  }
}
