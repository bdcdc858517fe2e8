// Footage, recording and replay: frames drawn here are recorded by FrameRecorder (FFV1 and PNG),
// replayed through FileCamera with their sidecar, and must come back pixel for pixel with the same
// exposure times, sequence numbers and belt travel; plus image folders, patterns, the sidecar's
// errors and the recorded belt.
#include <doctest/doctest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "cell/camera/file_camera.hpp"
#include "cell/camera/frame_recorder.hpp"
#include "cell/camera/make_camera.hpp"
#include "cell/camera/recorded_belt.hpp"
#include "cell/camera/sidecar.hpp"

using namespace cell::camera;
using plc_io::IoCode;
using plc_io::IoStatus;
using plc_io::TimeNs;

namespace {

namespace fs = std::filesystem;

struct TempDir {
  fs::path path;
  explicit TempDir(const std::string& tag)
      : path(fs::temp_directory_path() / fmt::format("cell-file-camera-{}-{}", tag, ::getpid())) {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
};

// Noise over a moving bar: every pixel value occurs, so a lossy codec could not pass.
cv::Mat drawn_frame(int index, int width = 96, int height = 64) {
  cv::Mat image(height, width, CV_8UC1);
  std::mt19937 rng(static_cast<unsigned>(index) * 7919u + 1u);
  std::uniform_int_distribution<int> noise(0, 255);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) image.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(noise(rng));
  cv::rectangle(image, cv::Rect((index * 5) % width, 10, 12, 30), cv::Scalar(255), cv::FILLED);
  return image;
}

struct Recorded {
  Frame frame;
  double travel_mm = 0.0;
};

// Frames with uneven exposure times, sequence gaps and an irregular belt.
std::vector<Recorded> drawn_run(int count) {
  std::vector<Recorded> run;
  TimeNs t = 1'000'000'123;
  std::uint64_t sequence = 40;
  double travel = 12.345678901234567;
  for (int i = 0; i < count; ++i) {
    Recorded r;
    r.frame.image = drawn_frame(i);
    r.frame.exposure = t;
    r.frame.sequence = sequence;
    r.travel_mm = travel;
    run.push_back(r);
    t += 33'333'333 + 1'000 * (i % 3);
    sequence += (i == 4) ? 3 : 1;  // two frames the camera made never reached the recording
    travel += 1.0 / 3.0 + 0.01 * i;
  }
  return run;
}

void record(const std::string& folder, RecordingFormat format, const std::vector<Recorded>& run) {
  FrameRecorderConfig config;
  config.folder = folder;
  config.format = format;
  config.queue_frames = run.size();  // nothing dropped here: the drop test is below
  FrameRecorder recorder(config);
  for (const Recorded& r : run) REQUIRE(recorder.submit(r.frame, r.travel_mm));
  recorder.close();
  const RecorderCounts counts = recorder.counts();
  CHECK(counts.frames_written == run.size());
  CHECK(counts.frames_dropped == 0);
  CHECK(counts.write_errors == 0);
  CHECK(recorder.format() == format);
}

void check_replay(const std::string& folder, const std::vector<Recorded>& run) {
  plc_io::VirtualClock clock;
  CameraConfig config = parse_camera_shorthand("file:" + folder);
  std::unique_ptr<Camera> camera = make_camera(config, clock);
  std::unique_ptr<plc_io::BeltPosition> belt = make_recorded_belt(config);
  REQUIRE(belt != nullptr);
  REQUIRE(camera->open().ok());
  CHECK(camera->info().width == 96);
  CHECK(camera->info().height == 64);
  for (std::size_t i = 0; i < run.size(); ++i) {
    CAPTURE(i);
    Frame frame;
    const IoStatus s = camera->grab(frame, 0);
    REQUIRE_MESSAGE(s.ok(), s.message);
    CHECK(frame.exposure == run[i].frame.exposure);
    CHECK(frame.sequence == run[i].frame.sequence);
    CHECK(clock.now() == frame.exposure);  // the replay runs on the recording's clock
    REQUIRE(frame.image.type() == CV_8UC1);
    REQUIRE(frame.image.size() == run[i].frame.image.size());
    CHECK(cv::norm(frame.image, run[i].frame.image, cv::NORM_INF) == 0);
    plc_io::BeltSample sample;
    REQUIRE(belt->read(frame.exposure, sample).ok());
    CHECK(sample.travel_mm == run[i].travel_mm);  // bit for bit
  }
  Frame after;
  const IoStatus end = camera->grab(after, 0);
  CHECK(end.code == IoCode::end_of_stream);
  CHECK(end.message == fmt::format("camera 'file:{}': end of stream after {} frames", folder, run.size()));
  CHECK(camera->at_end());
  CHECK(camera->grab(after, 0).code == IoCode::end_of_stream);  // and it stays at the end
  CHECK(camera->stats().frames_delivered == run.size());
  CHECK(camera->stats().frames_missed == 2);
}

}  // namespace

TEST_CASE("an_ffv1_recording_replays_every_pixel_timestamp_sequence_and_belt_travel") {
  TempDir dir("ffv1");
  const std::string folder = (dir.path / "run").string();
  const std::vector<Recorded> run = drawn_run(12);
  record(folder, RecordingFormat::ffv1, run);
  CHECK(fs::exists(fs::path(folder) / kRecordingVideo));
  check_replay(folder, run);
}

TEST_CASE("a_png_recording_replays_every_pixel_timestamp_sequence_and_belt_travel") {
  TempDir dir("png");
  const std::string folder = (dir.path / "run").string();
  const std::vector<Recorded> run = drawn_run(7);
  record(folder, RecordingFormat::png, run);
  CHECK(fs::exists(fs::path(folder) / kRecordingImages / "000006.png"));
  check_replay(folder, run);
}

TEST_CASE("a_raw_recording_replays_every_pixel_timestamp_sequence_and_belt_travel") {
  TempDir dir("raw");
  const std::string folder = (dir.path / "run").string();
  const std::vector<Recorded> run = drawn_run(9);
  record(folder, RecordingFormat::raw, run);
  // Header (8-byte magic, width, height) then every frame uncompressed.
  CHECK(fs::file_size(fs::path(folder) / kRecordingRaw) == 16u + 9u * 96u * 64u);
  check_replay(folder, run);
}

TEST_CASE("a_raw_file_without_its_header_is_refused_by_name") {
  TempDir dir("rawbad");
  const fs::path folder = dir.path / "run";
  record(folder.string(), RecordingFormat::raw, drawn_run(1));
  { std::ofstream(folder / kRecordingRaw, std::ios::trunc) << "not a recording"; }
  plc_io::VirtualClock clock;
  std::unique_ptr<Camera> camera = make_camera(parse_camera_shorthand("file:" + folder.string()), clock);
  const IoStatus s = camera->open();
  CHECK(s.code == IoCode::config);
  CHECK(s.message.find("frames.raw' is not a raw recording") != std::string::npos);
}

TEST_CASE("the_sidecar_is_one_json_object_per_frame") {
  TempDir dir("sidecar");
  const std::string folder = (dir.path / "run").string();
  record(folder, RecordingFormat::ffv1, drawn_run(2));
  std::ifstream in(fs::path(folder) / kRecordingSidecar);
  std::string first, second, third;
  std::getline(in, first);
  std::getline(in, second);
  CHECK_FALSE(std::getline(in, third));
  CHECK(first == R"({"belt_travel_mm":12.345678901234567,"exposure_ns":1000000123,"index":0,"sequence":40})");
  CHECK(second.find(R"("index":1,"sequence":41})") != std::string::npos);
}

TEST_CASE("a_recorder_never_blocks_a_full_queue_drops_and_counts") {
  TempDir dir("drops");
  FrameRecorderConfig config;
  config.folder = (dir.path / "run").string();
  config.queue_frames = 2;
  FrameRecorder recorder(config);
  // 1280x1024 frames handed over far faster than FFV1 encodes them.
  Frame frame;
  frame.image = cv::Mat(1024, 1280, CV_8UC1);
  cv::randu(frame.image, 0, 256);
  int accepted = 0;
  for (int i = 0; i < 40; ++i) {
    frame.sequence = static_cast<std::uint64_t>(i);
    frame.exposure = (i + 1) * 10'000'000;
    accepted += recorder.submit(frame, 0.5 * i);
  }
  recorder.close();
  const RecorderCounts counts = recorder.counts();
  CHECK(counts.frames_submitted == 40);
  CHECK(counts.frames_dropped > 0);
  CHECK(counts.frames_written + counts.frames_dropped == 40);
  CHECK(counts.frames_written == static_cast<std::uint64_t>(accepted));
  CHECK_FALSE(recorder.submit(frame, 0.0));  // closed
  // What was written replays, its sequence gaps showing the drops.
  plc_io::VirtualClock clock;
  FileCamera replay({config.folder, "", 0, 0, 0}, clock);
  CHECK(replay.sidecar().size() == counts.frames_written);
}

TEST_CASE("a_folder_that_already_holds_a_recording_is_refused") {
  TempDir dir("twice");
  const std::string folder = (dir.path / "run").string();
  record(folder, RecordingFormat::png, drawn_run(1));
  FrameRecorderConfig config;
  config.folder = folder;
  CHECK_THROWS_WITH_AS(FrameRecorder{config},
                       fmt::format("record: '{}' already holds a recording (frames.jsonl)", folder).c_str(),
                       std::invalid_argument);
}

TEST_CASE("a_folder_of_images_plays_in_name_order_at_the_configured_rate") {
  TempDir dir("folder");
  for (int i = 0; i < 5; ++i) {
    cv::Mat bgr;
    cv::cvtColor(drawn_frame(i), bgr, cv::COLOR_GRAY2BGR);  // colour on disk, mono8 out
    REQUIRE(cv::imwrite((dir.path / fmt::format("shot-{:02d}.png", 4 - i)).string(), bgr));
  }
  plc_io::VirtualClock clock;
  clock.sleep_until(500);
  FileCameraConfig config;
  config.path = dir.path.string();
  config.frame_rate_hz = 20.0;
  FileCamera camera(config, clock);
  REQUIRE(camera.open().ok());
  CHECK(camera.info().frame_rate_hz == 20.0);
  for (int i = 0; i < 5; ++i) {
    Frame frame;
    REQUIRE(camera.grab(frame, 0).ok());
    CHECK(frame.sequence == static_cast<std::uint64_t>(i));
    CHECK(frame.exposure == 500 + i * 50'000'000);
    CHECK(cv::norm(frame.image, drawn_frame(4 - i), cv::NORM_INF) == 0);  // shot-00 holds frame 4
  }
  Frame frame;
  CHECK(camera.grab(frame, 0).code == IoCode::end_of_stream);
}

TEST_CASE("an_image_pattern_without_a_rate_is_refused_at_open") {
  TempDir dir("pattern");
  for (int i = 0; i < 3; ++i)
    REQUIRE(cv::imwrite((dir.path / fmt::format("f{:03d}.png", i)).string(), drawn_frame(i)));
  plc_io::VirtualClock clock;
  FileCameraConfig config;
  config.path = (dir.path / "f%03d.png").string();
  FileCamera no_rate(config, clock);
  const IoStatus s = no_rate.open();
  CHECK(s.code == IoCode::config);
  CHECK(s.message.find("has no frame rate: give camera.file.frame_rate_hz or a sidecar") != std::string::npos);
  config.frame_rate_hz = 10;
  FileCamera camera(config, clock);
  REQUIRE(camera.open().ok());
  int frames = 0;
  Frame frame;
  while (camera.grab(frame, 0).ok()) CHECK(cv::norm(frame.image, drawn_frame(frames++), cv::NORM_INF) == 0);
  CHECK(frames == 3);
  CHECK(camera.at_end());
}

TEST_CASE("a_frame_of_the_wrong_size_is_dropped_as_corrupt_and_the_footage_goes_on") {
  TempDir dir("size");
  REQUIRE(cv::imwrite((dir.path / "a.png").string(), drawn_frame(0)));
  REQUIRE(cv::imwrite((dir.path / "b.png").string(), drawn_frame(1, 50, 40)));
  REQUIRE(cv::imwrite((dir.path / "c.png").string(), drawn_frame(2)));
  plc_io::VirtualClock clock;
  FileCamera camera({dir.path.string(), "", 5.0, 96, 64}, clock);
  REQUIRE(camera.open().ok());
  Frame frame;
  CHECK(camera.grab(frame, 0).ok());
  const IoStatus bad = camera.grab(frame, 0);
  CHECK(is_corrupt_frame(bad));
  CHECK(bad.message.find("frame 1 is 50x40 with 1 channels, expected 96x64 gray: dropped") != std::string::npos);
  CHECK(camera.grab(frame, 0).ok());
  CHECK(frame.sequence == 2);
  CHECK(camera.stats().frames_corrupt == 1);
}

namespace {

std::string sidecar_error(const std::string& text) {
  TempDir dir("bad-sidecar");
  const std::string path = (dir.path / "frames.jsonl").string();
  std::ofstream(path) << text;
  try {
    read_sidecar(path);
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    return what.substr(path.size());  // the rest names the line and the key
  }
  return "no error";
}

}  // namespace

TEST_CASE("a_bad_sidecar_names_its_line_and_key") {
  const std::string ok0 = R"({"index":0,"sequence":5,"exposure_ns":1000,"belt_travel_mm":1.5})" "\n";
  CHECK(sidecar_error("") == ": the sidecar has no frames");
  CHECK(sidecar_error("{\"index\":0,\n").find(":1: not JSON") == 0);
  CHECK(sidecar_error("[1,2]\n") == ":1: expected one JSON object per line");
  CHECK(sidecar_error(R"({"index":1,"sequence":5,"exposure_ns":1000})") == ":1: index: expected 0, got 1");
  CHECK(sidecar_error(R"({"index":0,"exposure_ns":1000})") == ":1: sequence: missing");
  CHECK(sidecar_error(R"({"index":0,"sequence":-2,"exposure_ns":1000})") ==
        ":1: sequence: expected an integer >= 0, got -2");
  CHECK(sidecar_error(R"({"index":0,"sequence":0,"exposure_ns":1000,"speed":3})") == ":1: speed: unknown key");
  CHECK(sidecar_error(ok0 + R"({"index":1,"sequence":6,"exposure_ns":1000,"belt_travel_mm":2})") ==
        ":2: exposure_ns: expected more than the previous line's 1000, got 1000");
  CHECK(sidecar_error(ok0 + R"({"index":1,"sequence":5,"exposure_ns":2000,"belt_travel_mm":2})") ==
        ":2: sequence: expected more than the previous line's 5, got 5");
  CHECK(sidecar_error(ok0 + R"({"index":1,"sequence":6,"exposure_ns":2000})") ==
        ":2: belt_travel_mm: given on some lines and not on others");
  CHECK(sidecar_error(R"({"index":0,"sequence":0,"exposure_ns":1,"belt_travel_mm":"far"})") ==
        R"(:1: belt_travel_mm: expected a finite number, got "far")");
}

TEST_CASE("a_missing_sidecar_or_footage_is_a_start_up_error_naming_the_key") {
  plc_io::VirtualClock clock;
  TempDir dir("missing");
  CHECK_THROWS_WITH_AS(FileCamera({(dir.path / "none.mkv").string(), "", 0, 0, 0}, clock),
                       fmt::format("camera.file.path: '{}' does not exist", (dir.path / "none.mkv").string()).c_str(),
                       std::invalid_argument);
  CHECK_THROWS_WITH_AS(FileCamera({dir.path.string(), "", 0, 0, 0}, clock),
                       fmt::format("camera.file.path: '{}' holds no footage (no frames.mkv, no images)",
                                   dir.path.string()).c_str(),
                       std::invalid_argument);
  REQUIRE(cv::imwrite((dir.path / "a.png").string(), drawn_frame(0)));
  CHECK_THROWS_WITH_AS(FileCamera({dir.path.string(), "/nonexistent.jsonl", 0, 0, 0}, clock),
                       "camera.file.sidecar: '/nonexistent.jsonl' does not exist", std::invalid_argument);
}

TEST_CASE("the_recorded_belt_interpolates_between_frames_and_carries_on_outside_them") {
  std::vector<SidecarRecord> records = {{0, 0, 1'000'000'000, 10.0},
                                        {1, 1, 1'100'000'000, 14.0},
                                        {2, 2, 1'300'000'000, 14.0}};
  RecordedBelt belt(records);
  plc_io::BeltSample s;
  REQUIRE(belt.read(1'050'000'000, s).ok());
  CHECK(s.travel_mm == doctest::Approx(12.0));
  CHECK(s.speed_mm_s == doctest::Approx(40.0));
  CHECK(s.time == 1'050'000'000);
  REQUIRE(belt.read(1'200'000'000, s).ok());  // the belt stood still between frames 1 and 2
  CHECK(s.travel_mm == 14.0);
  CHECK(s.speed_mm_s == 0.0);
  REQUIRE(belt.read(900'000'000, s).ok());  // before the first frame: the first segment's speed
  CHECK(s.travel_mm == doctest::Approx(6.0));
  REQUIRE(belt.read(1'100'000'000, s).ok());
  CHECK(s.travel_mm == 14.0);
  records.back().belt_travel_mm.reset();
  CHECK_THROWS_AS(RecordedBelt{records}, std::invalid_argument);
  CHECK_THROWS_AS(RecordedBelt{std::vector<SidecarRecord>{}}, std::invalid_argument);
}
