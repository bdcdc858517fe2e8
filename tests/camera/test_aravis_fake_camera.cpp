// AravisCamera against Aravis's own GigE Vision fake camera served in this process on 127.0.0.1
// (GvFakeCamera), with every frame drawn by this test's fill callback: frames travel over real
// GVCP/GVSP through the kernel's loopback to the ordinary camera API.
//
// The process first moves itself into a private network namespace with only loopback up; without
// the privilege to do that it runs no Aravis at all and says "SKIPPED: ...".
#include <doctest/doctest.h>

#include <cstdint>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "aravis_test_network.hpp"
#include "cell/camera/aravis_camera.hpp"
#include "cell/camera/camera_list.hpp"
#include "cell/camera/frame_stamps.hpp"
#include "cell/camera/gv_fake_camera.hpp"
#include "cell/camera/pixel_format.hpp"
#include "pixel_packing.hpp"

using namespace cell::camera;
using plc_io::IoCode;
using plc_io::IoStatus;
using plc_io::ns_from_ms;

namespace {


constexpr int kWidth = 320;
constexpr int kHeight = 240;

// Frame `index` as this test draws it: noise from the index, and the index itself in the first
// four pixels, so a received image tells which frame it claims to be.
cv::Mat drawn(std::uint64_t index) {
  cv::Mat image(kHeight, kWidth, CV_8UC1);
  cv::RNG rng(index * 2654435761u + 7u);
  rng.fill(image, cv::RNG::UNIFORM, 0, 256);
  for (int i = 0; i < 4; ++i) image.at<std::uint8_t>(0, i) = static_cast<std::uint8_t>(index >> (8 * i));
  return image;
}

std::uint64_t index_in(const cv::Mat& image) {
  std::uint64_t index = 0;
  for (int i = 0; i < 4; ++i) index |= static_cast<std::uint64_t>(image.at<std::uint8_t>(0, i)) << (8 * i);
  return index;
}

AravisCameraConfig config_for(const GvFakeCamera& fake) {
  AravisCameraConfig c;
  c.device_id = fake.device_id();
  c.width = kWidth;
  c.height = kHeight;
  c.frame_rate_hz = 100.0;
  c.exposure_time_us = 1000.0;
  c.buffer_count = 8;
  c.frame_timeout = ns_from_ms(1000);
  return c;
}

// Pixel values of frame `index` in a `bits`-deep format: noise from the index, with the index's
// bytes in the top 8 bits of the first four pixels (so index_in() reads it after conversion).
std::vector<std::vector<unsigned>> deep_values(std::uint64_t index, int bits) {
  cv::RNG rng(index * 31u + static_cast<unsigned>(bits));
  std::vector<std::vector<unsigned>> rows(kHeight, std::vector<unsigned>(kWidth));
  for (auto& row : rows)
    for (unsigned& v : row) v = static_cast<unsigned>(rng.uniform(0, 1 << bits));
  for (int i = 0; i < 4; ++i) {
    const unsigned byte = static_cast<unsigned>(index >> (8 * i)) & 0xFFu;
    rows[0][static_cast<std::size_t>(i)] = (byte << (bits - 8)) | (rows[0][static_cast<std::size_t>(i)] & ((1u << (bits - 8)) - 1u));
  }
  return rows;
}

// What the cell must make of frame `index`: each value's 8 most significant bits.
cv::Mat expected_mono8(std::uint64_t index, int bits) {
  const auto values = deep_values(index, bits);
  cv::Mat image(kHeight, kWidth, CV_8UC1);
  for (int y = 0; y < kHeight; ++y)
    for (int x = 0; x < kWidth; ++x)
      image.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(values[static_cast<std::size_t>(y)][static_cast<std::size_t>(x)] >> (bits - 8));
  return image;
}

}  // namespace

TEST_CASE("frames_drawn_by_the_fill_callback_arrive_pixel_for_pixel_over_gige_vision") {
  SKIP_WITHOUT_PRIVATE_NETWORK();
  GvFakeCamera fake({"CELLF1", {}, 0.0},
                    mono8_fill([](std::uint64_t index, std::uint64_t, cv::Mat& image) { drawn(index).copyTo(image); }));
  plc_io::SteadyClock clock;
  AravisCamera camera(config_for(fake), clock);
  IoStatus s = camera.open();
  REQUIRE_MESSAGE(s.ok(), s.message);
  CHECK(camera.device_description() == "Aravis Fake serial CELLF1");
  std::uint64_t previous_index = 0;
  std::uint64_t previous_sequence = 0;
  for (int i = 0; i < 40; ++i) {
    Frame frame;
    s = camera.grab(frame, ns_from_ms(1000));
    CAPTURE(i);
    REQUIRE_MESSAGE(s.ok(), s.message);
    REQUIRE(frame.image.size() == cv::Size(kWidth, kHeight));
    const std::uint64_t index = index_in(frame.image);
    CHECK(cv::norm(frame.image, drawn(index), cv::NORM_INF) == 0);
    if (i > 0) {
      // The camera's block id moves with the fill's index (the fake starts near 65535: a wrap).
      CHECK(index > previous_index);
      CHECK(frame.sequence - previous_sequence == index - previous_index);
    }
    previous_index = index;
    previous_sequence = frame.sequence;
  }
  const CameraStats stats = camera.stats();
  CHECK(stats.frames_delivered == 40);
  CHECK(stats.frames_corrupt == 0);
  CHECK(stats.stream_completed >= 40);
  CHECK(stats.packets_received > 40);
  CHECK(stats.packet_size_bytes > 0);
  CHECK(stats.socket_buffer_granted_bytes > 0);
  CHECK(stats.connected);
  camera.close();
  CHECK_FALSE(camera.stats().connected);
}

TEST_CASE("deep_and_packed_pixel_formats_arrive_as_their_8_most_significant_bits") {
  SKIP_WITHOUT_PRIVATE_NETWORK();
  const std::vector<std::string> formats = {"Mono10", "Mono12", "Mono12Packed", "Mono10Packed",
                                            "Mono12p", "Mono10p", "Mono16"};
  GvFakeCamera fake({"CELLF2", formats, 0.0});
  // The payload is packed by this test's own packer, from the formats' definitions.
  fake.set_fill([](FakeFrame& frame) {
    const PixelFormat* f = find_pixel_format(frame.pixel_format);
    std::memset(frame.data, 0, frame.size);
    if (f == nullptr || frame.width != kWidth || frame.height != kHeight) return;
    const auto values = deep_values(frame.index, f->bits);
    const std::size_t row = row_bytes(*f, frame.width);
    for (int y = 0; y < frame.height; ++y)
      testing::pack_row(*f, values[static_cast<std::size_t>(y)], frame.data + row * static_cast<std::size_t>(y));
  });
  plc_io::SteadyClock clock;
  for (const std::string& name : formats) {
    CAPTURE(name);
    AravisCameraConfig config = config_for(fake);
    config.pixel_format = name;
    AravisCamera camera(config, clock);
    const IoStatus s = camera.open();
    REQUIRE_MESSAGE(s.ok(), s.message);
    const int bits = find_pixel_format(name)->bits;
    for (int i = 0; i < 6; ++i) {
      Frame frame;
      const IoStatus g = camera.grab(frame, ns_from_ms(1000));
      CAPTURE(i);
      REQUIRE_MESSAGE(g.ok(), g.message);
      REQUIRE(frame.image.type() == CV_8UC1);
      REQUIRE(frame.image.size() == cv::Size(kWidth, kHeight));
      CHECK(cv::norm(frame.image, expected_mono8(index_in(frame.image), bits), cv::NORM_INF) == 0);
    }
    CHECK(camera.stats().frames_corrupt == 0);
  }
}

TEST_CASE("a_bayer_camera_is_converted_to_gray_and_a_format_it_lacks_is_refused") {
  SKIP_WITHOUT_PRIVATE_NETWORK();
  GvFakeCamera fake({"CELLF3", {}, 0.0});
  // A flat mosaic: R 200, G 100, B 40 in the RG layout; its gray is BT.601's 0.299R+0.587G+0.114B.
  fake.set_fill([](FakeFrame& frame) {
    for (int y = 0; y < frame.height; ++y)
      for (int x = 0; x < frame.width; ++x)
        frame.data[static_cast<std::size_t>(y * frame.width + x)] =
            (y % 2 == 0) ? (x % 2 == 0 ? 200 : 100) : (x % 2 == 0 ? 100 : 40);
  });
  plc_io::SteadyClock clock;
  AravisCameraConfig config = config_for(fake);
  config.pixel_format = "BayerRG8";
  AravisCamera camera(config, clock);
  IoStatus s = camera.open();
  REQUIRE_MESSAGE(s.ok(), s.message);
  Frame frame;
  s = camera.grab(frame, ns_from_ms(1000));
  REQUIRE_MESSAGE(s.ok(), s.message);
  const double luma = 0.299 * 200 + 0.587 * 100 + 0.114 * 40;
  const cv::Mat inner = frame.image(cv::Rect(4, 4, kWidth - 8, kHeight - 8));
  double lo = 0, hi = 0;
  cv::minMaxLoc(inner, &lo, &hi);
  CHECK(lo >= luma - 1.5);
  CHECK(hi <= luma + 1.5);
  camera.close();

  config.pixel_format = "Mono12Packed";  // this fake camera offers only its own formats
  AravisCamera lacking(config, clock);
  s = lacking.open();
  CHECK(s.code == IoCode::config);
  CHECK(s.message == "camera 'Aravis-Fake-CELLF3': does not offer pixel format Mono12Packed");
}

TEST_CASE("under_a_software_trigger_one_frame_comes_per_trigger_and_waiting_is_no_fault") {
  SKIP_WITHOUT_PRIVATE_NETWORK();
  GvFakeCamera fake({"CELLF4", {}, 0.0},
                    mono8_fill([](std::uint64_t index, std::uint64_t, cv::Mat& image) { drawn(index).copyTo(image); }));
  plc_io::SteadyClock clock;
  AravisCameraConfig config = config_for(fake);
  config.trigger = TriggerMode::software;
  config.frame_timeout = ns_from_ms(300);
  AravisCamera camera(config, clock);
  IoStatus s = camera.open();
  REQUIRE_MESSAGE(s.ok(), s.message);
  Frame frame;
  // No trigger, no frame; and longer than frame_timeout without a trigger is no silence.
  for (int i = 0; i < 3; ++i) {
    s = camera.grab(frame, ns_from_ms(150));
    CHECK(s.code == IoCode::timeout);
    CHECK(s.message == "camera 'Aravis-Fake-CELLF4': no frame within 150 ms");
  }
  CHECK(camera.stats().watchdog_trips == 0);
  std::uint64_t previous = 0;
  for (int i = 0; i < 5; ++i) {
    CAPTURE(i);
    REQUIRE(camera.software_trigger().ok());
    s = camera.grab(frame, ns_from_ms(1000));
    REQUIRE_MESSAGE(s.ok(), s.message);
    CHECK(cv::norm(frame.image, drawn(index_in(frame.image)), cv::NORM_INF) == 0);
    if (i > 0) CHECK(frame.sequence == previous + 1);  // one frame per trigger, none between
    previous = frame.sequence;
    CHECK(camera.grab(frame, ns_from_ms(60)).code == IoCode::timeout);
  }
  CHECK(camera.stats().frames_delivered == 5);
  camera.close();

  config.trigger = TriggerMode::free_running;
  AravisCamera free_running(config, clock);
  REQUIRE(free_running.open().ok());
  s = free_running.software_trigger();
  CHECK(s.code == IoCode::config);
  CHECK(s.message == "camera 'Aravis-Fake-CELLF4': software trigger with trigger free_running configured");
}

// The camera's clock is the test's here: it runs at a tenth of the frames' pace (1 ms per frame at
// 100 frames/s), so exposures stamped from it step by at most 1 ms a frame, where arrival times
// step by about 10 ms. The mapper keeps the smallest (arrival - camera) offset seen, and that one
// grows with every frame, so within its window each step is the camera's step, never more, however
// late the frames arrive.
TEST_CASE("with_timestamps_from_the_device_exposures_step_with_the_cameras_clock_not_the_arrivals") {
  SKIP_WITHOUT_PRIVATE_NETWORK();
  constexpr plc_io::TimeNs kCameraTickNs = 1'000'000;
  const FakeFill draw =
      mono8_fill([](std::uint64_t index, std::uint64_t, cv::Mat& image) { drawn(index).copyTo(image); });
  GvFakeCamera fake({"CELLF8", {}, 0.0}, [draw](FakeFrame& frame) {
    draw(frame);
    frame.timestamp_ns = 1'000'000'000u + frame.index * static_cast<std::uint64_t>(kCameraTickNs);
  });
  plc_io::SteadyClock clock;
  AravisCameraConfig config = config_for(fake);
  config.timestamp_source = TimestampSource::device;
  AravisCamera camera(config, clock);
  IoStatus s = camera.open();
  REQUIRE_MESSAGE(s.ok(), s.message);
  Frame previous;
  const plc_io::TimeNs started = clock.now();
  constexpr int kFrames = 30;  // within DeviceClockMapper::kWindow
  static_assert(kFrames < static_cast<int>(DeviceClockMapper::kWindow));
  std::uint64_t first_index = 0, last_index = 0;
  plc_io::TimeNs first_exposure = 0;
  for (int i = 0; i < kFrames; ++i) {
    Frame frame;
    s = camera.grab(frame, ns_from_ms(1000));
    CAPTURE(i);
    REQUIRE_MESSAGE(s.ok(), s.message);
    last_index = index_in(frame.image);
    if (i == 0) {
      first_index = last_index;
      first_exposure = frame.exposure;
    } else {
      const auto ticks = static_cast<plc_io::TimeNs>(last_index - index_in(previous.image));
      const plc_io::TimeNs step = frame.exposure - previous.exposure;
      CHECK(step >= 0);
      CHECK(step <= ticks * kCameraTickNs);
    }
    CHECK(frame.exposure <= clock.now());
    previous = frame;
  }
  const plc_io::TimeNs spanned = previous.exposure - first_exposure;
  MESSAGE("exposures span " << plc_io::ms_from_ns(spanned) << " ms over " << last_index - first_index
                            << " camera ticks, grabbed in " << plc_io::ms_from_ns(clock.now() - started) << " ms");
  CHECK(spanned <= static_cast<plc_io::TimeNs>(last_index - first_index) * kCameraTickNs);
}

TEST_CASE("incomplete_frames_are_returned_as_corrupt_counted_and_never_as_images") {
  SKIP_WITHOUT_PRIVATE_NETWORK();
  GvFakeCamera fake({"CELLF5", {}, 0.01},
                    mono8_fill([](std::uint64_t index, std::uint64_t, cv::Mat& image) { drawn(index).copyTo(image); }));
  plc_io::SteadyClock clock;
  AravisCameraConfig config = config_for(fake);
  config.packet_resend = false;  // a lost packet stays lost
  AravisCamera camera(config, clock);
  IoStatus s = camera.open();
  REQUIRE_MESSAGE(s.ok(), s.message);
  int good = 0, corrupt = 0;
  for (int i = 0; i < 60; ++i) {
    Frame frame;
    s = camera.grab(frame, ns_from_ms(1000));
    if (is_corrupt_frame(s)) {
      ++corrupt;
      CHECK(frame.image.empty());
      CHECK(s.message.find("incomplete") != std::string::npos);
      continue;
    }
    REQUIRE_MESSAGE(s.ok(), s.message);
    ++good;
    CHECK(cv::norm(frame.image, drawn(index_in(frame.image)), cv::NORM_INF) == 0);
  }
  MESSAGE(good << " complete frames, " << corrupt << " incomplete");
  const CameraStats stats = camera.stats();
  CHECK(corrupt > 0);
  CHECK(good > 0);
  CHECK(stats.frames_corrupt == static_cast<std::uint64_t>(corrupt));
  CHECK(stats.frames_delivered == static_cast<std::uint64_t>(good));
  CHECK(stats.packets_missing > 0);
  CHECK(stats.resend_requests == 0);
}

TEST_CASE("the_socket_buffer_asked_for_is_granted_up_to_the_kernels_limit") {
  SKIP_WITHOUT_PRIVATE_NETWORK();
  GvFakeCamera fake({"CELLF6", {}, 0.0});
  plc_io::SteadyClock clock;
  AravisCameraConfig config = config_for(fake);
  config.socket_buffer_bytes = 64 * 1024;
  AravisCamera camera(config, clock);
  REQUIRE(camera.open().ok());
  Frame frame;
  for (int i = 0; i < 3; ++i) REQUIRE(camera.grab(frame, ns_from_ms(1000)).ok());
  long rmem_max = 0;
  std::ifstream("/proc/sys/net/core/rmem_max") >> rmem_max;
  const CameraStats stats = camera.stats();
  CHECK(stats.socket_buffer_requested_bytes == 64 * 1024);
  // Linux books twice what it was asked (the overhead), capped by rmem_max.
  CHECK(stats.socket_buffer_granted_bytes == 2 * std::min<long>(64 * 1024, rmem_max));
}

TEST_CASE("the_camera_listing_finds_the_fake_camera_with_its_identity") {
  SKIP_WITHOUT_PRIVATE_NETWORK();
  GvFakeCamera fake({"CELLF7", {}, 0.0});
  const std::vector<AravisDeviceInfo> devices = list_aravis_devices();
  REQUIRE(devices.size() == 1);
  CHECK(devices[0].id == "Aravis-Fake-CELLF7");
  CHECK(devices[0].vendor == "Aravis");
  CHECK(devices[0].model == "Fake");
  CHECK(devices[0].serial == "CELLF7");
  CHECK(devices[0].protocol == "GigEVision");
  CHECK(devices[0].address == "127.0.0.1");
}
