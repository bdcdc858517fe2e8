// The simulated camera's fault injection (SimFaults), seen through the Camera interface as the
// loop sees it: silence (timeout), dropped frames (sequence gaps), corrupt frames (kCorruptFrame,
// no image), a stalled frame thread (a frame handed over late, the ones exposed meanwhile after it)
// and a blind band (parts in a stretch of the view not seen), each over the frames it names, and
// normal frames around them.
#include <doctest/doctest.h>

#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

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

TEST_CASE("sim_camera_stall_hands_the_stalled_frame_over_late_and_the_waiting_ones_after_it") {
  sim::SimFaults faults;
  faults.stall_at_frame = 2;  // exposed at 100 ms (20 frames/s)
  faults.stall_ms = 300.0;
  sim::Line line(small_line());
  plc_io::VirtualClock clock;
  sim::SimCamera camera(line, clock, faults);
  REQUIRE(camera.open().ok());
  camera::Frame f;
  for (int i = 0; i < 2; ++i) REQUIRE(camera.grab(f, plc_io::ns_from_ms(150)).ok());
  CHECK(clock.now() == plc_io::ns_from_ms(50));
  // The stall outlasts the grab's timeout: the thread was not there to give up.
  REQUIRE(camera.grab(f, plc_io::ns_from_ms(150)).ok());
  CHECK(f.sequence == 2);
  CHECK(f.exposure == plc_io::ns_from_ms(100));  // stamped with its true exposure
  CHECK(clock.now() == plc_io::ns_from_ms(400));
  // Frames 3..8 were exposed during the stall: they come at once, in order, with their exposures.
  for (std::uint64_t seq = 3; seq <= 8; ++seq) {
    REQUIRE(camera.grab(f, 0).ok());
    CHECK(f.sequence == seq);
    CHECK(f.exposure == plc_io::ns_from_ms(50.0 * static_cast<double>(seq)));
  }
  CHECK(clock.now() == plc_io::ns_from_ms(400));
  REQUIRE(camera.grab(f, plc_io::ns_from_ms(150)).ok());  // frame 9 is waited for, not stalled
  CHECK(f.sequence == 9);
  CHECK(clock.now() == plc_io::ns_from_ms(450));
  CHECK(camera.stats().frames_delivered == 10);
}

namespace {

// The frames of two cameras on identical lines, one with `faults`: the frames that differ.
std::vector<std::uint64_t> frames_changed_by(const sim::SimFaults& faults, int n) {
  const auto plain = grab_n({}, n);
  const auto faulty = grab_n(faults, n);
  std::vector<std::uint64_t> changed;
  for (int i = 0; i < n; ++i) {
    REQUIRE(plain[i].status.ok());
    REQUIRE(faulty[i].status.ok());
    if (cv::norm(plain[i].frame.image, faulty[i].frame.image, cv::NORM_INF) > 0) changed.push_back(plain[i].frame.sequence);
  }
  return changed;
}

// The band over frames 1..60.
sim::SimFaults blind_band(double from_x_mm, double to_x_mm) {
  sim::SimFaults f;
  f.blind_from_frame = 1;
  f.blind_frames = 60;
  f.blind_from_x_mm = from_x_mm;
  f.blind_to_x_mm = to_x_mm;
  return f;
}

}  // namespace

TEST_CASE("sim_camera_blind_band_hides_the_parts_reaching_into_it_over_its_frames_only") {
  // 160 px at 3 px/mm: the view spans x = -26.7 .. 26.7 mm. At 40 mm/s the first gear crosses it
  // in about 1.8 s, frames 0..40 at 20 frames/s.
  const auto hidden = frames_changed_by(blind_band(-100.0, 100.0), 80);  // the whole view
  REQUIRE_FALSE(hidden.empty());  // a part was in view, and was hidden
  CHECK(hidden.front() >= 1);
  CHECK(hidden.back() < 61);
  // A band beside the view hides nothing: a gear (20 mm) that reaches 50 mm lies wholly past 26.7.
  CHECK(frames_changed_by(blind_band(50.0, 100.0), 80).empty());

  // Half the view: the pixels it changes are those of a part reaching into the band, never
  // upstream of it by more than a part's length (a gear is 20 mm: 60 px).
  const auto plain = grab_n({}, 80);
  const auto faulty = grab_n(blind_band(0.0, 100.0), 80);
  int changed_frames = 0;
  for (std::size_t i = 0; i < plain.size(); ++i) {
    cv::Mat diff;
    cv::absdiff(plain[i].frame.image, faulty[i].frame.image, diff);
    const cv::Rect changed = cv::boundingRect(diff > 0);
    if (changed.empty()) continue;
    ++changed_frames;
    CAPTURE(i);
    CHECK(changed.x + changed.width > 80);  // it reaches past the optical axis (x = 0, column 80)
    CHECK(changed.x >= 80 - 60 - 2);
  }
  CHECK(changed_frames > 0);
  CHECK(changed_frames < static_cast<int>(hidden.size()));  // fewer frames than with the whole view blind
}
