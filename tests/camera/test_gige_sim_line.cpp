// The simulated line over real GigE Vision on loopback: Aravis's fake camera, served in this process
// on 127.0.0.1, draws the simulator's frames (the line rendered at the cell's time as it makes each
// frame) and sends them over GVCP/GVSP; the composition root opens it as camera kind aravis, with
// the simulated line's belt, arm and truth behind it (RunHooks::simulated_world). A wall-clock run
// through that path gives the same verdicts as the same run through the simulator's own camera.
//
// The process first moves itself into a private network namespace with only loopback up; without
// the privilege to do that it runs no Aravis at all and says "SKIPPED: ...".
#include <doctest/doctest.h>

#include <atomic>
#include <map>
#include <memory>
#include <utility>

#include "aravis_test_network.hpp"
#include "cell/app/sim_run.hpp"
#include "cell/camera/gv_fake_camera.hpp"

using namespace cell;
using plc_io::IoCode;
using plc_io::IoStatus;

namespace {

// The simulated line as the fake camera sees it: rendered at the cell's time when the camera makes
// the frame, less half the exposure (the cell stamps a frame at its mid-exposure). Before the run's
// clock starts the line is drawn at time 0.
class LineOverGige {
 public:
  void attach(sim::Line* line) { line_.store(line); }
  void start(const plc_io::Clock& clock) { clock_.store(&clock); }
  void draw(cv::Mat& image, double exposure_us) {
    sim::Line* line = line_.load();
    const plc_io::Clock* clock = clock_.load();
    if (line == nullptr) return;
    const plc_io::TimeNs t = clock ? clock->now() - static_cast<plc_io::TimeNs>(exposure_us * 500.0) : 0;
    cv::Mat frame;
    line->render(std::max<plc_io::TimeNs>(t, 0), frame);
    frame.copyTo(image);
  }

 private:
  std::atomic<sim::Line*> line_{nullptr};
  std::atomic<const plc_io::Clock*> clock_{nullptr};
};

// The run's frames are those exposed from the line's time 0 (the camera streams from open(), a
// moment before the run starts) until the line's end, when the run ends as the simulator's does.
class LineRun final : public camera::Camera {
 public:
  LineRun(std::unique_ptr<camera::Camera> camera, const sim::Line& line) : camera_(std::move(camera)), line_(line) {}
  std::string name() const override { return camera_->name(); }
  IoStatus open() override { return camera_->open(); }
  void close() override { camera_->close(); }
  camera::CameraInfo info() const override { return camera_->info(); }
  camera::CameraStats stats() const override { return camera_->stats(); }
  bool at_end() const override { return ended_; }
  IoStatus grab(camera::Frame& out, plc_io::TimeNs timeout) override {
    IoStatus s = camera_->grab(out, timeout);
    while (s.ok() && out.exposure < 0) s = camera_->grab(out, timeout);
    if (s.ok() && out.exposure > line_.end_time()) {
      ended_ = true;
      return IoStatus::fail(IoCode::end_of_stream, "the simulated line's run is over");
    }
    return s;
  }

 private:
  std::unique_ptr<camera::Camera> camera_;
  const sim::Line& line_;
  bool ended_ = false;
};

app::SimRunOptions wall_clock_run() {
  app::SimRunOptions o;
  o.product = "gear";
  o.parts = 8;
  o.speed_mm_s = 80.0;
  o.frame_rate_hz = 10.0;
  o.defect_rate = 0.5;
  o.seed = 11;
  o.real_time = true;
  o.recipes_dir = CELL_SOURCE_DIR "/recipes/products";
  return o;
}

// Each known part's verdict: accepted or not. (A defective part's reason may differ, defect or low
// score, when the two runs judge it on views a few millimetres apart: the cameras' frames are not
// exposed at the same instants.)
std::map<std::uint64_t, bool> verdicts_by_part(const app::RunResult& r) {
  std::map<std::uint64_t, bool> by_part;
  for (const auto& v : r.verdicts) {
    REQUIRE(v.part.has_value());
    by_part[v.part->index] = v.event.verdict.accept;
  }
  return by_part;
}

}  // namespace

TEST_CASE("the_simulated_line_over_gige_vision_gives_the_verdicts_of_the_simulators_own_camera") {
  SKIP_WITHOUT_PRIVATE_NETWORK();
  const app::SimRunOptions options = wall_clock_run();
  constexpr double kExposureUs = 1000.0;
  LineOverGige view;
  camera::GvFakeCamera fake({"CELLG1", {}, 0.0}, camera::mono8_fill([&](std::uint64_t, std::uint64_t, cv::Mat& image) {
                              view.draw(image, kExposureUs);
                            }));
  app::LineConfig gige = app::to_line_config(options);
  gige.camera_config.kind = camera::CameraKind::aravis;
  gige.camera_config.aravis.device_id = fake.device_id();
  gige.camera_config.aravis.exposure_time_us = kExposureUs;
  // The fake camera stamps each frame when it makes it (its clock: the host's CLOCK_REALTIME): the
  // cell maps that onto its own clock, without the time the frame then takes to arrive.
  gige.camera_config.aravis.timestamp_source = camera::TimestampSource::device;
  gige.clock = app::ClockKind::wall;
  app::RunHooks hooks;
  hooks.simulated_world = true;
  hooks.wrap_camera = [&](std::unique_ptr<camera::Camera> cam, sim::Line* line) -> std::unique_ptr<camera::Camera> {
    REQUIRE(line != nullptr);
    view.attach(line);
    return std::make_unique<LineRun>(std::move(cam), *line);
  };
  hooks.clock_started = [&](const plc_io::Clock& clock) { view.start(clock); };
  const app::RunResult over_gige = app::run_line(gige, hooks);
  const app::RunResult own_camera = app::run_simulated_line(options, false);

  REQUIRE(over_gige.tables.size() == 1);
  REQUIRE(own_camera.tables.size() == 1);
  const line::RunTable& g = over_gige.tables[0];
  const line::RunTable& s = own_camera.tables[0];
  INFO("over GigE: " << line::to_json(g).dump());
  INFO("simulator's camera: " << line::to_json(s).dump());
  CHECK(fake.frames_filled() > 0);
  CHECK(g.counters.frames > 0);
  CHECK(g.counters.camera_faults == 0);
  CHECK(g.counters.frames_corrupt == 0);
  CHECK(g.counters.belt_faults == 0);
  REQUIRE(g.truth.has_value());
  REQUIRE(s.truth.has_value());
  for (const line::TruthScore* t : {&*g.truth, &*s.truth}) {
    CHECK(t->escapes == 0);
    CHECK(t->false_rejects == 0);
    CHECK(t->never_judged == 0);
  }
  CHECK(g.truth->parts_on_belt == s.truth->parts_on_belt);
  CHECK(g.counters.parts == s.counters.parts);
  CHECK(verdicts_by_part(over_gige) == verdicts_by_part(own_camera));
  MESSAGE("over GigE: reject error mean " << g.arm->error_mean_mm << " mm, bias " << g.arm->error_bias_mm
                                         << " mm, max " << g.arm->error_max_mm << " mm; the simulator's camera: mean "
                                         << s.arm->error_mean_mm << " mm, bias " << s.arm->error_bias_mm << " mm, max "
                                         << s.arm->error_max_mm << " mm");
}
