// The simulated camera's fault injection (SimFaults), seen through the Camera interface as the
// loop sees it: silence (timeout), dropped frames (sequence gaps) and corrupt frames
// (kCorruptFrame, no image), each over the frames it names, and normal frames around them.
#include <doctest/doctest.h>

#include <string>
#include <vector>

#include "cell/camera/camera.hpp"
#include "cell/sim/line.hpp"
#include "cell/sim/twins.hpp"

using namespace cell;
using plc_io::IoCode;
using plc_io::IoStatus;

namespace {

sim::LineConfig small_line() {
  sim::LineConfig c;
  c.parts = 3;
  c.width_px = 160;
  c.height_px = 120;
  c.frame_rate_hz = 20.0;
  return c;
}

struct Grab {
  IoStatus status;
  camera::Frame frame;
};

std::vector<Grab> grab_n(sim::SimFaults faults, int n) {
  sim::Line line(small_line());
  plc_io::VirtualClock clock;
  sim::SimCamera camera(line, clock, faults);
  REQUIRE(camera.open().ok());
  std::vector<Grab> grabs;
  for (int i = 0; i < n; ++i) {
    Grab g;
    g.status = camera.grab(g.frame, plc_io::ns_from_ms(150));
    grabs.push_back(g);
  }
  return grabs;
}

}  // namespace

TEST_CASE("sim_camera_dropped_frames_leave_a_gap_in_the_sequence") {
  sim::SimFaults faults;
  faults.camera_drop_from_frame = 3;
  faults.camera_dropped_frames = 2;
  const auto grabs = grab_n(faults, 5);
  std::vector<std::uint64_t> sequences;
  for (const Grab& g : grabs) {
    REQUIRE(g.status.ok());
    sequences.push_back(g.frame.sequence);
  }
  CHECK(sequences == std::vector<std::uint64_t>{0, 1, 2, 5, 6});
  // Frame 5 is exposed when frame 5 would be, not early.
  CHECK(grabs[3].frame.exposure == plc_io::ns_from_ms(250));

  sim::Line line(small_line());
  plc_io::VirtualClock clock;
  sim::SimCamera camera(line, clock, faults);
  REQUIRE(camera.open().ok());
  camera::Frame f;
  for (int i = 0; i < 4; ++i) REQUIRE(camera.grab(f, plc_io::ns_from_s(1)).ok());
  CHECK(camera.stats().frames_missed == 2);
  CHECK(camera.stats().frames_delivered == 4);
}

TEST_CASE("sim_camera_corrupt_frames_are_reported_as_corrupt_and_carry_no_image") {
  sim::SimFaults faults;
  faults.camera_corrupt_from_frame = 2;
  faults.camera_corrupt_frames = 2;
  const auto grabs = grab_n(faults, 5);
  CHECK(grabs[0].status.ok());
  CHECK(grabs[1].status.ok());
  for (int i : {2, 3}) {
    CAPTURE(i);
    CHECK(camera::is_corrupt_frame(grabs[i].status));
    CHECK(grabs[i].status.message ==
          "sim-camera: frame " + std::to_string(i) + " incomplete (injected): dropped");
    CHECK(grabs[i].frame.image.empty());
  }
  REQUIRE(grabs[4].status.ok());
  CHECK(grabs[4].frame.sequence == 4);
  CHECK(grabs[4].frame.image.size() == cv::Size(160, 120));
}

TEST_CASE("sim_camera_falls_silent_for_the_frames_named_then_streams_again") {
  sim::SimFaults faults;
  faults.camera_silent_from_frame = 1;
  faults.camera_silent_frames = 3;
  const auto grabs = grab_n(faults, 6);
  CHECK(grabs[0].status.ok());
  for (int i : {1, 2, 3}) {
    CAPTURE(i);
    CHECK(grabs[i].status.code == IoCode::timeout);
    CHECK_FALSE(camera::is_corrupt_frame(grabs[i].status));
  }
  REQUIRE(grabs[4].status.ok());
  CHECK(grabs[4].frame.sequence == 4);
  CHECK(grabs[5].frame.sequence == 5);
}

TEST_CASE("sim_camera_without_faults_delivers_every_frame_in_order") {
  const auto grabs = grab_n({}, 6);
  for (std::size_t i = 0; i < grabs.size(); ++i) {
    REQUIRE(grabs[i].status.ok());
    CHECK(grabs[i].frame.sequence == i);
  }
}

TEST_CASE("sim_camera_waits_no_longer_than_the_grab_timeout_for_a_frame_due_later") {
  sim::Line line(small_line());  // 20 frames/s: frame 1 is due at 50 ms
  plc_io::VirtualClock clock;
  sim::SimCamera camera(line, clock);
  REQUIRE(camera.open().ok());
  camera::Frame f;
  REQUIRE(camera.grab(f, 0).ok());
  CHECK(f.sequence == 0);
  const IoStatus s = camera.grab(f, plc_io::ns_from_ms(20));
  CHECK(s.code == IoCode::timeout);
  CHECK(clock.now() == plc_io::ns_from_ms(20));
  REQUIRE(camera.grab(f, plc_io::ns_from_ms(40)).ok());  // the frame still comes, at its time
  CHECK(f.sequence == 1);
  CHECK(f.exposure == plc_io::ns_from_ms(50));
  CHECK(camera.stats().grab_timeouts == 1);
  CHECK(camera.stats().frames_missed == 0);
}
