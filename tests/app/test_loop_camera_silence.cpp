// The frame watchdog of the real-time loop, driven by hand the way the composition's two threads
// drive it (acquire() on one, handle() on the other): a failed grab is judged at the instant it
// returned, not when a processing thread running behind gets to it, and two frames with frames
// missing between them (dropped by the queue) are no camera silence, while two consecutive frames
// far apart are. Empty belt images, a configured-speed belt, a virtual clock.
#include <doctest/doctest.h>

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "cell/camera/camera.hpp"
#include "cell/line/cell_loop.hpp"
#include "plc_io/belt_sources.hpp"
#include "plc_io/clock.hpp"
#include "recipes/library.hpp"

using cell::camera::Frame;
using cell::line::CellLoop;
using plc_io::IoCode;
using plc_io::IoStatus;
using plc_io::ns_from_ms;
using plc_io::TimeNs;

namespace {

constexpr double kFrameRateHz = 10.0;
constexpr TimeNs kWatchdog = 300'000'000;  // 300 ms, three frame periods

// The loop only asks a camera for its name, size and rate here: the test hands it the grabs.
class HandFedCamera final : public cell::camera::Camera {
 public:
  std::string name() const override { return "hand-fed"; }
  IoStatus open() override { return IoStatus::success(); }
  void close() override {}
  cell::camera::CameraInfo info() const override { return {640, 480, kFrameRateHz}; }
  IoStatus grab(Frame&, TimeNs) override { return IoStatus::fail(IoCode::timeout, "not used"); }
};

class CountingOutput final : public plc_io::RejectOutput {
 public:
  std::string name() const override { return "counting"; }
  IoStatus open() override { return IoStatus::success(); }
  void close() override {}
  IoStatus pulse(TimeNs, TimeNs) override {
    ++pulses;
    return IoStatus::success();
  }
  int pulses = 0;
};

Frame empty_belt(std::uint64_t sequence, TimeNs exposure) {
  return {cv::Mat(480, 640, CV_8UC1, cv::Scalar(45)), exposure, sequence};
}

struct Rig {
  HandFedCamera camera;
  plc_io::ConfiguredSpeedBelt belt{100.0};
  CountingOutput reject;
  plc_io::VirtualClock clock;
  std::vector<cell::line::PartEvent> verdicts;
  CellLoop loop;

  static CellLoop make(Rig& r) {
    const recipes::RecipeLibrary library(std::string(CELL_SOURCE_DIR) + "/recipes/products");
    auto recipe = library.load_by_name("gear20");
    REQUIRE(recipe.has_value());
    cell::line::LoopConfig config;
    config.frame_timeout = kWatchdog;
    return CellLoop({r.camera, r.belt, r.reject, r.clock, nullptr}, cell::line::Inspector(recipe.value(), config.frame),
                    config, [&r](const cell::line::PartEvent& e) { r.verdicts.push_back(e); });
  }
  Rig() : loop(make(*this)) {}

  void at(TimeNs t) { clock.sleep_until(t); }
  void frame(std::uint64_t sequence, TimeNs exposure) { loop.handle(IoStatus::success(), empty_belt(sequence, exposure), clock.now()); }
  void failed_grab(TimeNs returned_at) { loop.handle(IoStatus::fail(IoCode::timeout, "no frame"), Frame{}, returned_at); }
};

}  // namespace

TEST_CASE("a failed grab is judged at the instant it returned, not when it is processed") {
  Rig r;
  r.at(ns_from_ms(10));
  r.frame(1, 0);
  REQUIRE_FALSE(r.loop.faults().camera);
  // The grab gave up 100 ms after the last frame; the processing thread, behind, sees it 2 s later.
  r.at(ns_from_ms(2000));
  r.failed_grab(ns_from_ms(100));
  CHECK_FALSE(r.loop.faults().camera);
  CHECK_FALSE(r.loop.in_safe_state());
  CHECK(r.loop.counters().camera_faults == 0);
  // A grab that returned past the watchdog is a silence, however soon it is processed.
  r.failed_grab(ns_from_ms(400));
  CHECK(r.loop.faults().camera);
  CHECK(r.loop.in_safe_state());
  CHECK(r.loop.counters().camera_faults == 1);
}

TEST_CASE("frames missing between two frames are no camera silence; consecutive frames far apart are") {
  SUBCASE("forty-nine frames dropped between two") {
    Rig r;
    r.at(ns_from_ms(10));
    r.frame(1, 0);
    r.at(ns_from_ms(5010));
    r.frame(51, ns_from_ms(5000));
    CHECK_FALSE(r.loop.faults().camera);
    CHECK(r.loop.counters().camera_faults == 0);
    CHECK(r.loop.counters().frames_dropped == 49);  // the loss is counted, and judged as a timing fault
  }
  SUBCASE("the next frame, five seconds later") {
    Rig r;
    r.at(ns_from_ms(10));
    r.frame(1, 0);
    r.at(ns_from_ms(5010));
    r.frame(2, ns_from_ms(5000));
    CHECK(r.loop.faults().camera);
    CHECK(r.loop.counters().camera_faults == 1);
  }
  SUBCASE("the next frame after failed grabs that each took a sequence number") {
    Rig r;
    r.at(ns_from_ms(10));
    r.frame(1, 0);
    for (int k = 1; k <= 3; ++k) r.failed_grab(ns_from_ms(50 * k));
    r.at(ns_from_ms(1010));
    r.frame(5, ns_from_ms(1000));  // frames 2-4 were the failed grabs: the camera was silent for 1 s
    CHECK(r.loop.faults().camera);
  }
}
