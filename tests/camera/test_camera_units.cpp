// Pure pieces of the camera backends and the factory: block id unwrapping, device clock mapping,
// the frame watchdog, mono8 conversion, configuration checks.
#include <doctest/doctest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <stdexcept>
#include <string>

#include <opencv2/core.hpp>

#include "cell/camera/aravis_camera.hpp"
#include "cell/camera/frame_stamps.hpp"
#include "cell/camera/frame_watchdog.hpp"
#include "cell/camera/camera_list.hpp"
#include "cell/camera/make_camera.hpp"
#include "cell/camera/pixel_format.hpp"

using namespace cell::camera;
using plc_io::ns_from_ms;

// camera.packet_socket: auto takes the UDP socket (no 5 ms wait in the packet ring) only where the
// kernel lets its buffer hold 3 frames; an explicit true or false is obeyed.
TEST_CASE("the_gige_stream_reader_is_the_udp_socket_only_where_its_buffer_holds_three_frames") {
  using cell::camera::StreamReader;
  using cell::camera::choose_stream_reader;
  const long vga = 640 * 480, sxga = 1280 * 1024;
  const long debian_default = 212992, raised = 4194304;
  // Auto, a raised rmem_max: the socket, asking for 8 frames (the kernel grants up to its cap).
  auto c = choose_stream_reader(StreamReader::automatic, raised, vga, 0);
  CHECK(c.udp_socket);
  CHECK(c.socket_buffer_bytes == 8 * vga);
  CHECK(c.why.find("UDP socket") != std::string::npos);
  // 1280x1024: 4 MiB holds 3.2 frames, enough.
  c = choose_stream_reader(StreamReader::automatic, raised, sxga, 0);
  CHECK(c.udp_socket);
  CHECK(c.socket_buffer_bytes == 8 * sxga);
  // Debian's default rmem_max holds under one 640x480 frame: the ring, and the log says what to raise.
  c = choose_stream_reader(StreamReader::automatic, debian_default, vga, 0);
  CHECK_FALSE(c.udp_socket);
  CHECK(c.socket_buffer_bytes == 0);
  CHECK(c.why.find("raise it to at least " + std::to_string(3 * vga)) != std::string::npos);
  // Just under and at three frames.
  CHECK_FALSE(choose_stream_reader(StreamReader::automatic, 3 * vga - 1, vga, 0).udp_socket);
  CHECK(choose_stream_reader(StreamReader::automatic, 3 * vga, vga, 0).udp_socket);
  // A configured buffer too small for three frames keeps the ring, and is still asked for.
  c = choose_stream_reader(StreamReader::automatic, raised, vga, 500000);
  CHECK_FALSE(c.udp_socket);
  CHECK(c.socket_buffer_bytes == 500000);
  // An unreadable rmem_max is no proof: the ring.
  CHECK_FALSE(choose_stream_reader(StreamReader::automatic, -1, vga, 0).udp_socket);
  // Explicit settings.
  CHECK_FALSE(choose_stream_reader(StreamReader::packet_ring, raised, vga, 0).udp_socket);
  c = choose_stream_reader(StreamReader::udp_socket, debian_default, vga, 0);
  CHECK(c.udp_socket);
  CHECK(c.socket_buffer_bytes == 8 * vga);
  CHECK(choose_stream_reader(StreamReader::udp_socket, raised, vga, 4000000).socket_buffer_bytes == 4000000);
}

TEST_CASE("gige_block_ids_count_on_across_the_16_bit_wrap_which_skips_zero") {
  BlockIdUnwrapper ids;
  CHECK(ids.next(65533) == 65533);
  CHECK(ids.next(65534) == 65534);
  CHECK(ids.next(65535) == 65535);
  CHECK(ids.next(1) == 65536);
  CHECK(ids.next(2) == 65537);
  CHECK(ids.next(5) == 65540);  // three frames lost: the gap shows
}

TEST_CASE("a_block_id_count_that_restarts_still_gives_an_increasing_sequence") {
  BlockIdUnwrapper ids;
  CHECK(ids.next(500) == 500);
  CHECK(ids.next(501) == 501);
  CHECK(ids.next(1) == 502);  // not near the top: a restart, not a wrap
  CHECK(ids.next(2) == 503);
  CHECK(ids.next(2) == 504);  // a repeated id still moves on
}

TEST_CASE("a_frame_that_comes_late_gets_its_own_number_and_leaves_the_count_alone") {
  BlockIdUnwrapper ids;
  CHECK(ids.next(10) == 10);
  CHECK(ids.next(12) == 12);
  CHECK_FALSE(ids.last_was_late());
  CHECK(ids.next(11) == 11);  // closed after 12 (Aravis gave up on it later)
  CHECK(ids.last_was_late());
  CHECK(ids.next(13) == 13);  // the count goes on from 12, not from 11
  CHECK_FALSE(ids.last_was_late());
  // Across the wrap: 65535 and 65534 come after 1.
  BlockIdUnwrapper wrapped;
  CHECK(wrapped.next(65533) == 65533);
  CHECK(wrapped.next(1) == 65536);
  CHECK(wrapped.next(65535) == 65535);
  CHECK(wrapped.last_was_late());
  CHECK(wrapped.next(65534) == 65534);
  CHECK(wrapped.next(2) == 65537);
  // Further back than any stream keeps in flight: a restart, counted as one step.
  CHECK(ids.next(200) == 200);
  CHECK(ids.next(200 - BlockIdUnwrapper::kLateWindow) == 200 - BlockIdUnwrapper::kLateWindow);
  CHECK(ids.last_was_late());
  CHECK(ids.next(199 - BlockIdUnwrapper::kLateWindow) == 201);
  CHECK_FALSE(ids.last_was_late());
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
  const std::int64_t offset = 1'700'000'000'000'000'000;                  // device clock far away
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

std::string shorthand_error(const std::string& text) {
  try {
    parse_camera_shorthand(text);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "no error";
}

}  // namespace

TEST_CASE("make_camera_chooses_the_backend_by_kind") {
  plc_io::VirtualClock clock;
  CameraConfig config;
  config.kind = CameraKind::aravis;
  config.aravis.device_id = "Maker-Model-1";
  CHECK(make_camera(config, clock)->name() == "aravis:Maker-Model-1");
  config = parse_camera_shorthand("v4l2:2", config);
  CHECK(make_camera(config, clock)->name() == "v4l2:/dev/video2");
  config.kind = CameraKind::sim;
  CHECK(make_camera(config, clock, [] { return std::make_unique<StillCamera>(); })->name() ==
        "still");
}

TEST_CASE("live_cameras_come_wrapped_for_reconnection_unless_told_not_to") {
  plc_io::VirtualClock clock;
  CameraConfig config = parse_camera_shorthand("aravis:Maker-Model-1");
  CHECK(dynamic_cast<ReconnectingCamera*>(make_camera(config, clock).get()) != nullptr);
  config.reconnect = false;
  CHECK(dynamic_cast<AravisCamera*>(make_camera(config, clock).get()) != nullptr);
}

TEST_CASE("camera_shorthand_sets_the_kind_and_its_source_and_keeps_the_rest") {
  CameraConfig base;
  base.aravis.width = 1280;
  CameraConfig c = parse_camera_shorthand("aravis:Basler-acA1300-4711", base);
  CHECK(c.kind == CameraKind::aravis);
  CHECK(c.aravis.device_id == "Basler-acA1300-4711");
  CHECK(c.aravis.width == 1280);
  CHECK(parse_camera_shorthand("aravis").aravis.device_id.empty());  // the first camera found
  CHECK(parse_camera_shorthand("v4l2:/dev/video3").v4l2.device == "/dev/video3");
  CHECK(v4l2_device_path(parse_camera_shorthand("v4l2:1").v4l2.device) == "/dev/video1");
  CHECK(parse_camera_shorthand("file:run/frames.mkv").file.path == "run/frames.mkv");
  CHECK(parse_camera_shorthand("sim").kind == CameraKind::sim);
}

TEST_CASE("camera_shorthand_errors_say_what_was_expected") {
  CHECK(shorthand_error("gige:1") ==
        "--camera: expected KIND[:ARG] with KIND one of sim, aravis, v4l2 or file, got 'gige:1'");
  CHECK(shorthand_error("") ==
        "--camera: expected KIND[:ARG] with KIND one of sim, aravis, v4l2 or file, got ''");
  CHECK(shorthand_error("v4l2") ==
        "--camera: v4l2 expects a device path or index (v4l2:/dev/video0, v4l2:0), got 'v4l2'");
  CHECK(shorthand_error("v4l2:webcam") ==
        "--camera: v4l2 expects a device path or index (v4l2:/dev/video0, v4l2:0), got "
        "'v4l2:webcam'");
  CHECK(shorthand_error("v4l2:/dev/") ==
        "--camera: v4l2 expects a device path or index (v4l2:/dev/video0, v4l2:0), got "
        "'v4l2:/dev/'");
  CHECK(shorthand_error("file") == "--camera: file expects a path (file:PATH), got 'file'");
  CHECK(shorthand_error("sim:2") == "--camera: sim takes no argument, got 'sim:2'");
}

TEST_CASE("make_camera_names_the_key_of_a_bad_setting") {
  CameraConfig config;
  CHECK(error_of(config).find("camera.kind: 'sim' needs the simulated line") == 0);
  config.kind = CameraKind::aravis;
  config.aravis.width = 0;
  CHECK(error_of(config) == "camera.aravis.width: expected > 0 pixels, got 0");
  config.aravis.width = 640;
  config.aravis.buffer_count = 1;
  CHECK(error_of(config) == "camera.aravis.buffer_count: expected >= 2, got 1");
  config.aravis.buffer_count = 8;
  config.aravis.pixel_format = "YUV422";
  CHECK(error_of(config).find("camera.aravis.pixel_format: expected one of Mono8, Mono10, ") == 0);
  config.aravis.pixel_format = "Mono12Packed";
  config.aravis.packet_size_bytes = 100;
  CHECK(error_of(config) ==
        "camera.aravis.packet_size_bytes: expected 0 (negotiated) or 576..65000, got 100");
  config.aravis.packet_size_bytes = 0;
  config.aravis.trigger = TriggerMode::hardware;
  config.aravis.trigger_source.clear();
  CHECK(error_of(config).find("camera.aravis.trigger_source: expected") == 0);
  config.aravis.trigger_source = "Line0";
  config.reconnect_policy.max_delay = 0;
  CHECK(error_of(config) == "camera.reconnect.max_delay: expected >= first_delay");
  config.kind = CameraKind::file;
  CHECK(error_of(config).find("camera.file.path: expected") == 0);
  config.file.path = "/nonexistent/belt.mkv";
  CHECK(error_of(config) == "camera.file.path: '/nonexistent/belt.mkv' does not exist");
}

TEST_CASE("v4l2_settings_are_checked_before_any_device_is_touched") {
  CameraConfig config;
  config.kind = CameraKind::v4l2;
  CHECK(error_of(config) ==
        "camera.v4l2.device: expected a /dev/... path or an index (0 = /dev/video0), got ''");
  config.v4l2.device = "video0";
  CHECK(error_of(config) ==
        "camera.v4l2.device: expected a /dev/... path or an index (0 = /dev/video0), got 'video0'");
  config.v4l2.device = "/dev/video0";
  config.v4l2.width = -1;
  CHECK(error_of(config) == "camera.v4l2.width: expected >= 0 pixels (0 = as delivered), got -1");
  config.v4l2.width = 0;
  config.v4l2.frame_rate_hz = -5;
  CHECK(error_of(config) == "camera.v4l2.frame_rate_hz: expected >= 0 (0 = the device's), got -5");
  config.v4l2.frame_rate_hz = 30;
  config.v4l2.frame_timeout = 0;
  CHECK(error_of(config) == "camera.v4l2.frame_timeout: expected > 0 ms");
  CHECK(v4l2_device_path("0") == "/dev/video0");
  CHECK(v4l2_device_path("12") == "/dev/video12");
  CHECK(v4l2_device_path("-1").empty());
}

TEST_CASE("a_v4l2_device_that_is_not_there_is_unavailable_not_a_crash") {
  plc_io::SteadyClock clock;
  V4l2CameraConfig config;
  config.device = "/dev/video-cell-test-absent";
  V4l2Camera camera(config, clock);
  const plc_io::IoStatus s = camera.open();
  CHECK(s.code == plc_io::IoCode::unavailable);
  CHECK(s.message == "camera '/dev/video-cell-test-absent': OpenCV (V4L2) cannot open it");
  Frame frame;
  CHECK(camera.grab(frame, plc_io::ns_from_ms(1)).code == plc_io::IoCode::not_open);
}

TEST_CASE("the_v4l2_listing_reads_only_video_nodes_in_number_order") {
  // A folder standing in for /dev: nodes that are not devices report why they could not be
  // queried, other names are ignored.
  const auto dir = std::filesystem::temp_directory_path() / ("cell-v4l2-list-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  for (const char* name : {"video10", "video2", "videox", "media0", "video"})
    std::ofstream(dir / name) << "";
  const auto devices = list_v4l2_devices(dir.string());
  std::filesystem::remove_all(dir);
  REQUIRE(devices.size() == 2);
  CHECK(devices[0].path == (dir / "video2").string());
  CHECK(devices[1].path == (dir / "video10").string());
  CHECK(devices[0].error.find("VIDIOC_QUERYCAP") == 0);  // a plain file is no V4L2 device
  CHECK_FALSE(devices[0].video_capture);
}
