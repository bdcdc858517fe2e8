// Pure pieces of the camera backends and the factory: block id unwrapping, device clock mapping,
// the frame watchdog, mono8 conversion, configuration checks.
#include <doctest/doctest.h>

#include <random>
#include <stdexcept>
#include <string>

#include <opencv2/core.hpp>

#include "cell/camera/frame_stamps.hpp"
#include "cell/camera/frame_watchdog.hpp"
#include "cell/camera/make_camera.hpp"

using namespace cell::camera;
using plc_io::ns_from_ms;

TEST_CASE("gige_block_ids_count_on_across_the_16_bit_wrap_which_skips_zero") {
  BlockIdUnwrapper ids;
  CHECK(ids.next(65533) == 65533);
  CHECK(ids.next(65534) == 65534);
  CHECK(ids.next(65535) == 65535);
  CHECK(ids.next(1) == 65536);
  CHECK(ids.next(2) == 65537);
  CHECK(ids.next(5) == 65540);  // three frames lost: the gap shows
}

TEST_CASE("block_ids_wider_than_16_bits_are_taken_as_they_are") {
  BlockIdUnwrapper ids;
  CHECK(ids.next(70000) == 70000);
  CHECK(ids.next(70001) == 70001);
  CHECK(ids.next(1'000'000'000'000ULL) == 1'000'000'000'000ULL);
  ids.reset();
  CHECK(ids.next(7) == 7);
}

TEST_CASE("device_clock_maps_onto_the_host_with_the_smallest_observed_delay") {
  std::mt19937 rng(17);
  std::uniform_int_distribution<std::int64_t> delay(200'000, 3'000'000);  // 0.2 .. 3 ms transfer
  const std::int64_t offset = 1'700'000'000'000'000'000;                 // device clock far away
  DeviceClockMapper mapper;
  std::int64_t worst_error = 0;
  for (int i = 0; i < 500; ++i) {
    const std::int64_t device_ns = 5'000'000'000 + i * 10'000'000LL;
    const std::int64_t mapped = mapper.map(device_ns, device_ns - offset + delay(rng));
    const std::int64_t error = mapped - (device_ns - offset);
    CAPTURE(i);
    CHECK(error >= 200'000);  // never earlier than the fastest possible transfer
    if (i >= 64) worst_error = std::max(worst_error, error);
  }
  // Once the window is full the estimate sits near the smallest delay, far below the 3 ms jitter.
  CHECK(worst_error < 600'000);
}

TEST_CASE("watchdog_trips_once_per_silence_and_rearms_on_a_frame") {
  FrameWatchdog dog(ns_from_ms(100));
  dog.restart(ns_from_ms(1000));
  CHECK(dog.deadline() == ns_from_ms(1100));
  CHECK_FALSE(dog.check(ns_from_ms(1099)));
  CHECK(dog.check(ns_from_ms(1100)));
  CHECK(dog.check(ns_from_ms(1500)));
  CHECK(dog.trips() == 1);
  CHECK(dog.silent_for(ns_from_ms(1500)) == ns_from_ms(500));
  dog.frame_arrived(ns_from_ms(1600));
  CHECK_FALSE(dog.tripped());
  CHECK(dog.check(ns_from_ms(1800)));
  CHECK(dog.trips() == 2);
  CHECK(silence_message("cam", ns_from_ms(250)) == "camera 'cam' silent for 250 ms");
}

TEST_CASE("to_mono8_converts_colour_alpha_and_16_bit_images") {
  cv::Mat bgr(4, 5, CV_8UC3, cv::Scalar(90, 90, 90));
  cv::Mat bgra(4, 5, CV_8UC4, cv::Scalar(10, 10, 10, 255));
  cv::Mat deep(4, 5, CV_16UC1, cv::Scalar(0x8000));
  for (const cv::Mat& m : {to_mono8(bgr), to_mono8(bgra), to_mono8(deep)}) {
    CHECK(m.type() == CV_8UC1);
    CHECK(m.size() == cv::Size(5, 4));
  }
  CHECK(to_mono8(bgr).at<std::uint8_t>(2, 3) == 90);
  CHECK(to_mono8(bgra).at<std::uint8_t>(0, 0) == 10);
  CHECK(to_mono8(deep).at<std::uint8_t>(1, 1) == 128);
  CHECK(to_mono8(cv::Mat(2, 2, CV_8UC2)).empty());
}

namespace {

// Stands in for the simulated line's camera, which lives above this library.
class StillCamera final : public Camera {
 public:
  std::string name() const override { return "still"; }
  plc_io::IoStatus open() override { return {}; }
  void close() override {}
  CameraInfo info() const override { return {8, 8, 1.0}; }
  plc_io::IoStatus grab(Frame& out, plc_io::TimeNs) override {
    out.image = cv::Mat(8, 8, CV_8UC1, cv::Scalar(1));
    return {};
  }
};

std::string error_of(const CameraConfig& config, const SimCameraFactory& sim = {}) {
  plc_io::VirtualClock clock;
  try {
    make_camera(config, clock, sim);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "no error";
}

}  // namespace

TEST_CASE("make_camera_chooses_the_backend_by_kind") {
  plc_io::VirtualClock clock;
  CameraConfig config;
  config.kind = "aravis";
  config.aravis.device_id = "Maker-Model-1";
  CHECK(make_camera(config, clock)->name() == "aravis:Maker-Model-1");
  config.kind = "video";
  config.video.source = "belt.avi";
  CHECK(make_camera(config, clock)->name() == "video:belt.avi");
  config.kind = "sim";
  CHECK(make_camera(config, clock, [] { return std::make_unique<StillCamera>(); })->name() ==
        "still");
}

TEST_CASE("make_camera_names_the_key_of_a_bad_setting") {
  CameraConfig config;
  config.kind = "gige";
  CHECK(error_of(config) == "camera.kind: expected aravis, video or sim, got 'gige'");
  config.kind = "sim";
  CHECK(error_of(config).find("camera.kind: 'sim' needs the simulated line") == 0);
  config.kind = "aravis";
  config.aravis.width = 0;
  CHECK(error_of(config) == "camera.aravis.width: expected > 0 pixels, got 0");
  config.aravis.width = 640;
  config.aravis.buffer_count = 1;
  CHECK(error_of(config) == "camera.aravis.buffer_count: expected >= 2, got 1");
  config.kind = "video";
  CHECK(error_of(config).find("camera.video.source: expected") == 0);
}
