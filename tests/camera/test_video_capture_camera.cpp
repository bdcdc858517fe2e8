// VideoCaptureCamera against files this test writes itself: a PNG image sequence and an MJPG AVI.
#include <doctest/doctest.h>

#include <unistd.h>

#include <filesystem>
#include <string>

#include <fmt/format.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "cell/camera/video_capture_camera.hpp"

using namespace cell::camera;
using plc_io::IoCode;
using plc_io::ns_from_ms;

namespace {

constexpr int kWidth = 64;
constexpr int kHeight = 48;
constexpr int kFrames = 6;

// A frame that tells its index: a ramp shifted by 20 grey levels per frame.
cv::Mat test_frame(int index) {
  cv::Mat image(kHeight, kWidth, CV_8UC1);
  for (int y = 0; y < kHeight; ++y)
    for (int x = 0; x < kWidth; ++x)
      image.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>((x + y + 20 * index) % 256);
  return image;
}

struct TempDir {
  std::filesystem::path path = std::filesystem::temp_directory_path() /
                               fmt::format("cell-camera-test-{}", ::getpid());
  TempDir() { std::filesystem::create_directories(path); }
  ~TempDir() { std::filesystem::remove_all(path); }
};

std::string write_png_sequence(const TempDir& dir) {
  for (int i = 0; i < kFrames; ++i) {
    cv::Mat bgr;
    cv::cvtColor(test_frame(i), bgr, cv::COLOR_GRAY2BGR);  // colour on disk, mono8 out
    REQUIRE(cv::imwrite((dir.path / fmt::format("frame_{:04d}.png", i)).string(), bgr));
  }
  return (dir.path / "frame_%04d.png").string();
}

VideoCaptureConfig config_for(const std::string& source) {
  VideoCaptureConfig config;
  config.source = source;
  config.frame_timeout = ns_from_ms(2000);
  return config;
}

}  // namespace

TEST_CASE("image_sequence_gives_every_frame_as_mono8_in_order_then_end_of_stream") {
  TempDir dir;
  plc_io::VirtualClock clock;
  VideoCaptureCamera camera(config_for(write_png_sequence(dir)), clock);
  REQUIRE(camera.open().ok());
  CHECK(camera.info().width == kWidth);
  CHECK(camera.info().height == kHeight);
  for (int i = 0; i < kFrames; ++i) {
    Frame frame;
    const plc_io::IoStatus s = camera.grab(frame, ns_from_ms(2000));
    CAPTURE(i);
    REQUIRE_MESSAGE(s.ok(), s.message);
    CHECK(frame.image.type() == CV_8UC1);
    CHECK(frame.image.size() == cv::Size(kWidth, kHeight));
    CHECK(frame.sequence == static_cast<std::uint64_t>(i));
    CHECK(cv::norm(frame.image, test_frame(i), cv::NORM_INF) == 0.0);
  }
  Frame frame;
  const plc_io::IoStatus end = camera.grab(frame, ns_from_ms(2000));
  CHECK(end.code == IoCode::unavailable);
  CHECK(end.message.find("end of stream after 6 frames") != std::string::npos);
  CHECK(camera.at_end());
  CHECK(camera.counters().frames_ok == kFrames);
  camera.close();
  CHECK(camera.grab(frame, 0).code == IoCode::not_open);
}

TEST_CASE("file_played_at_a_frame_rate_stamps_frames_on_the_cells_clock") {
  TempDir dir;
  plc_io::VirtualClock clock;
  clock.sleep_until(ns_from_ms(1000));
  VideoCaptureConfig config = config_for(write_png_sequence(dir));
  config.frame_rate_hz = 25.0;
  VideoCaptureCamera camera(config, clock);
  REQUIRE(camera.open().ok());
  for (int i = 0; i < kFrames; ++i) {
    Frame frame;
    REQUIRE(camera.grab(frame, ns_from_ms(2000)).ok());
    CHECK(frame.exposure == ns_from_ms(1000 + 40 * i));
    CHECK(clock.now() >= frame.exposure);  // grab() waited for the frame's time
  }
}

TEST_CASE("reopening_a_file_starts_it_again") {
  TempDir dir;
  plc_io::VirtualClock clock;
  VideoCaptureCamera camera(config_for(write_png_sequence(dir)), clock);
  Frame frame;
  for (int round = 0; round < 2; ++round) {
    REQUIRE(camera.open().ok());
    REQUIRE(camera.grab(frame, ns_from_ms(2000)).ok());
    CHECK(frame.sequence == 0);
    CHECK(cv::norm(frame.image, test_frame(0), cv::NORM_INF) == 0.0);
  }
}

TEST_CASE("mjpg_video_file_gives_its_frames_as_mono8_then_end_of_stream") {
  TempDir dir;
  const std::string path = (dir.path / "belt.avi").string();
  {
    cv::VideoWriter writer(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 25.0,
                           cv::Size(kWidth, kHeight), true);
    REQUIRE(writer.isOpened());
    for (int i = 0; i < kFrames; ++i) {
      cv::Mat bgr;
      cv::cvtColor(test_frame(i), bgr, cv::COLOR_GRAY2BGR);
      writer.write(bgr);
    }
  }
  plc_io::VirtualClock clock;
  VideoCaptureCamera camera(config_for(path), clock);
  REQUIRE(camera.open().ok());
  CHECK(camera.info().frame_rate_hz == doctest::Approx(25.0));
  int frames = 0;
  Frame frame;
  plc_io::IoStatus s;
  while ((s = camera.grab(frame, ns_from_ms(2000))).ok() && frames < 2 * kFrames) {
    CAPTURE(frames);
    CHECK(frame.image.type() == CV_8UC1);
    CHECK(frame.image.size() == cv::Size(kWidth, kHeight));
    CHECK(frame.sequence == static_cast<std::uint64_t>(frames));
    // JPEG is lossy: the frame is close to what was written, and closer to it than to its neighbour.
    const double own = cv::norm(frame.image, test_frame(frames), cv::NORM_L1);
    const double next = cv::norm(frame.image, test_frame((frames + 1) % kFrames), cv::NORM_L1);
    CHECK(own / (kWidth * kHeight) < 3.0);
    CHECK(own < next);
    ++frames;
  }
  CHECK(frames == kFrames);
  CHECK(s.code == IoCode::unavailable);
  CHECK(camera.at_end());
}

TEST_CASE("frames_of_the_wrong_size_are_refused_and_counted") {
  TempDir dir;
  plc_io::VirtualClock clock;
  VideoCaptureConfig config = config_for(write_png_sequence(dir));
  config.width = kWidth * 2;
  VideoCaptureCamera camera(config, clock);
  REQUIRE(camera.open().ok());
  Frame frame;
  const plc_io::IoStatus s = camera.grab(frame, ns_from_ms(2000));
  CHECK(s.code == IoCode::protocol);
  CHECK(s.message.find("frame 0 is 64x48") != std::string::npos);
  CHECK(camera.counters().wrong_size == 1);
}

TEST_CASE("a_missing_file_is_a_config_error_naming_it") {
  plc_io::VirtualClock clock;
  VideoCaptureCamera camera(config_for("/nonexistent/belt.avi"), clock);
  const plc_io::IoStatus s = camera.open();
  CHECK(s.code == IoCode::config);
  CHECK(s.message == "video source '/nonexistent/belt.avi': no such file");
}

TEST_CASE("an_image_pattern_that_matches_nothing_has_no_frames") {
  TempDir dir;
  plc_io::VirtualClock clock;
  VideoCaptureCamera camera(config_for((dir.path / "none_%04d.png").string()), clock);
  const plc_io::IoStatus s = camera.open();
  CHECK_FALSE(s.ok());
  CHECK(s.message.find("none_%04d.png") != std::string::npos);
}
