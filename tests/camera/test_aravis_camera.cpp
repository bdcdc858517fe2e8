// AravisCamera against the real Aravis stack and its fake GigE Vision camera
// (arv-fake-gv-camera-0.8) speaking GVCP/GVSP on 127.0.0.1.
//
// The test process first moves itself into a private network namespace with only loopback up
// (unshare(CLONE_NEWNET)), because Aravis discovery broadcasts on every interface; children (the
// fake camera) and Aravis's threads inherit it. Without the privilege to do that it skips, saying
// so.
#include <doctest/doctest.h>

#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <opencv2/core.hpp>

#include "aravis_test_network.hpp"
#include "cell/camera/aravis_camera.hpp"
#include "cell/camera/reconnecting_camera.hpp"

using namespace cell::camera;
using plc_io::IoCode;
using plc_io::IoStatus;
using plc_io::ms_from_ns;
using plc_io::ns_from_ms;
using plc_io::TimeNs;

namespace {

constexpr const char* kFakeCameraProgram = "arv-fake-gv-camera-0.8";
constexpr const char* kSerial = "CELLT1";
constexpr const char* kDeviceId = "Aravis-Fake-CELLT1";  // "<vendor>-<model>-<serial>"


std::string find_in_path(const std::string& program) {
  const char* path = std::getenv("PATH");
  std::string dirs = path ? path : "/usr/bin:/bin";
  for (std::size_t start = 0; start <= dirs.size();) {
    const std::size_t end = std::min(dirs.find(':', start), dirs.size());
    const std::string candidate = dirs.substr(start, end - start) + "/" + program;
    if (::access(candidate.c_str(), X_OK) == 0) return candidate;
    start = end + 1;
  }
  return {};
}

// The fake camera as a child process, killed for good at the end of the test.
class FakeCamera {
 public:
  explicit FakeCamera(std::vector<std::string> extra = {}) : extra_(std::move(extra)) { start(); }
  FakeCamera(const FakeCamera&) = delete;
  FakeCamera& operator=(const FakeCamera&) = delete;
  ~FakeCamera() { kill(); }

  void start() {
    const std::string program = find_in_path(kFakeCameraProgram);
    REQUIRE_MESSAGE(!program.empty(),
                    kFakeCameraProgram << " not found on PATH: install Debian's aravis-tools");
    std::vector<std::string> args{program, "-i", "127.0.0.1", "-s", kSerial};
    args.insert(args.end(), extra_.begin(), extra_.end());
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_ = ::fork();
    REQUIRE_MESSAGE(pid_ >= 0, "fork: " << std::strerror(errno));
    if (pid_ == 0) {
      // Dies with the test, even if the test crashes: no camera left broadcasting behind it.
      ::prctl(PR_SET_PDEATHSIG, SIGKILL);
      ::execv(argv[0], argv.data());
      ::_exit(127);
    }
  }
  void kill() {
    if (pid_ <= 0) return;
    ::kill(pid_, SIGKILL);
    int status = 0;
    ::waitpid(pid_, &status, 0);
    pid_ = -1;
  }

 private:
  std::vector<std::string> extra_;
  pid_t pid_ = -1;
};

AravisCameraConfig fake_camera_config() {
  AravisCameraConfig c;
  c.device_id = kDeviceId;
  c.width = 320;
  c.height = 240;
  c.frame_rate_hz = 100.0;
  // The fake camera scales its ramp by 1 + gain + log10(exposure_us / 10000): these give scale 1,
  // so each frame is exactly (x + y + block id) mod 255.
  c.exposure_time_us = 10000.0;
  c.gain_db = 0.0;
  c.buffer_count = 4;
  c.frame_timeout = ns_from_ms(300);
  return c;
}

// The camera starts in a moment; each failed discovery costs Aravis 1 s, so try a few times.
IoStatus open_when_ready(Camera& camera) {
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  IoStatus s;
  for (int attempt = 0; attempt < 5; ++attempt) {
    s = camera.open();
    if (s.code != IoCode::unavailable) return s;
  }
  return s;
}

// The fake camera's diagonal ramp: true when every pixel is (x + y + top-left) mod 255.
bool is_fake_ramp(const cv::Mat& image) {
  const int origin = image.at<std::uint8_t>(0, 0);
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x)
      if (image.at<std::uint8_t>(y, x) != (x + y + origin) % 255) return false;
  return true;
}

// GigE Vision 1.x block id of the n-th frame counted across wraps (65535 is followed by 1).
std::uint64_t raw_block_id(std::uint64_t sequence) { return (sequence - 1) % 65535 + 1; }

// The next complete frame. Frames Aravis reports incomplete come back as corrupt, are counted and
// are never delivered: a loaded machine (and ThreadSanitizer's speed) lets the kernel drop stream
// packets when Aravis's thread runs late, so they may occur, but never more often than complete ones.
IoStatus grab_complete_frame(Camera& camera, Frame& frame, int& corrupt) {
  IoStatus s;
  for (int attempt = 0; attempt < 20; ++attempt) {
    s = camera.grab(frame, ns_from_ms(1000));
    if (!is_corrupt_frame(s)) return s;
    ++corrupt;
  }
  return s;
}

// Grabs `count` complete frames and checks size, format, pattern and sequence; the incomplete ones
// met on the way are counted by the camera as corrupt.
void grab_good_frames(Camera& camera, plc_io::Clock& clock, int count) {
  std::uint64_t previous = 0;
  TimeNs previous_exposure = 0;
  const std::uint64_t corrupt_before = camera.stats().frames_corrupt;
  int corrupt = 0;
  for (int i = 0; i < count; ++i) {
    Frame frame;
    const IoStatus s = grab_complete_frame(camera, frame, corrupt);
    CAPTURE(i);
    REQUIRE_MESSAGE(s.ok(), s.message);
    REQUIRE(frame.image.type() == CV_8UC1);
    REQUIRE(frame.image.size() == cv::Size(320, 240));
    CHECK(is_fake_ramp(frame.image));
    CHECK(frame.image.at<std::uint8_t>(0, 0) == raw_block_id(frame.sequence) % 255);
    if (i > 0) {
      CHECK(frame.sequence > previous);
      CHECK(frame.exposure > previous_exposure);
    }
    CHECK(frame.exposure <= clock.now());
    previous = frame.sequence;
    previous_exposure = frame.exposure;
  }
  if (corrupt > 0) MESSAGE(corrupt << " incomplete frame(s) among " << count << " complete ones");
  CHECK(camera.stats().frames_corrupt - corrupt_before == static_cast<std::uint64_t>(corrupt));
  CHECK(corrupt < count);
}

}  // namespace

TEST_CASE("aravis_camera_names_an_unknown_device_id") {
  SKIP_WITHOUT_PRIVATE_NETWORK();
  plc_io::SteadyClock clock;
  AravisCameraConfig config = fake_camera_config();
  config.device_id = "Nobody-Nothing-0000";
  AravisCamera camera(config, clock);
  const IoStatus s = camera.open();
  CHECK(s.code == IoCode::unavailable);
  CHECK(s.message.find("no camera with id 'Nobody-Nothing-0000' found") == 0);
  Frame frame;
  CHECK(camera.grab(frame, ns_from_ms(10)).code == IoCode::not_open);
}

TEST_CASE("aravis_camera_reports_the_settings_the_camera_refuses") {
  SKIP_WITHOUT_PRIVATE_NETWORK();
  FakeCamera fake;
  plc_io::SteadyClock clock;
  AravisCameraConfig config = fake_camera_config();
  config.gain_db = 50.0;  // the fake camera offers 0 .. 10 dB
  AravisCamera camera(config, clock);
  IoStatus s = open_when_ready(camera);
  CHECK(s.code == IoCode::config);
  CHECK(s.message == "camera 'Aravis-Fake-CELLT1': gain 50 dB is outside its range 0 .. 10 dB");

  config.gain_db = 0.0;
  config.width = 4096;  // the sensor is 2048 wide
  AravisCamera too_wide(config, clock);
  s = too_wide.open();
  CHECK(s.code == IoCode::config);
  CHECK(s.message.find("region 4096x240 is outside its range") != std::string::npos);

  config.width = 320;
  config.device_id.clear();  // the first camera found: the fake one, alone in this namespace
  AravisCamera first(config, clock);
  s = first.open();
  CHECK_MESSAGE(s.ok(), s.message);
  CHECK(first.device_description() == "Aravis Fake serial CELLT1");
}

TEST_CASE("aravis_camera_grabs_frames_trips_its_watchdog_when_the_camera_dies_and_recovers") {
  SKIP_WITHOUT_PRIVATE_NETWORK();
  FakeCamera fake;
  plc_io::SteadyClock clock;
  const AravisCameraConfig config = fake_camera_config();
  AravisCamera camera(config, clock);
  IoStatus s = open_when_ready(camera);
  REQUIRE_MESSAGE(s.ok(), s.message);
  CHECK(camera.device_description() == "Aravis Fake serial CELLT1");
  CHECK(camera.info().width == 320);
  CHECK(camera.info().frame_rate_hz == doctest::Approx(100.0));

  // 150 frames at 100 Hz: the fake camera starts its block ids at 65400, so they wrap on the way.
  grab_good_frames(camera, clock, 150);
  CHECK(camera.stats().frames_delivered == 150);

  // Kill the camera: Aravis says nothing for seconds; the watchdog speaks after frame_timeout.
  fake.kill();
  const TimeNs killed_at = clock.now();
  Frame frame;
  int good_after_kill = 0;  // frames already on their way when the camera died
  bool watchdog_spoke = false;
  for (int i = 0; i < 40 && !watchdog_spoke; ++i) {
    s = camera.grab(frame, ns_from_ms(100));
    if (s.ok()) ++good_after_kill;
    watchdog_spoke = s.code == IoCode::timeout && s.message.find("silent") != std::string::npos;
  }
  const TimeNs noticed = clock.now() - killed_at;
  MESSAGE("watchdog reported the dead camera "
          << ms_from_ns(noticed) << " ms after the kill (" << ms_from_ns(config.frame_timeout)
          << " ms frame_timeout, " << good_after_kill << " frames in flight): " << s.message);
  CHECK(good_after_kill <= config.buffer_count);
  REQUIRE(watchdog_spoke);
  CHECK(s.message.find("camera 'Aravis-Fake-CELLT1' silent for") == 0);
  // Within the watchdog time plus one grab, long before Aravis's own control-lost (seconds).
  CHECK(noticed < config.frame_timeout + ns_from_ms(700));
  CHECK(camera.stats().watchdog_trips == 1);

  // Later Aravis's heartbeat gives up too ("control-lost", from its own thread): unavailable.
  const TimeNs give_up = clock.now() + ns_from_ms(10000);
  while (s.code != IoCode::unavailable && clock.now() < give_up)
    s = camera.grab(frame, ns_from_ms(200));
  MESSAGE("control-lost after " << ms_from_ns(clock.now() - killed_at) << " ms");
  CHECK(s.code == IoCode::unavailable);
  CHECK(s.message == "camera 'Aravis-Fake-CELLT1': lost control of the camera (heartbeat failed)");
  CHECK(camera.control_lost_signals() >= 1);
  CHECK(camera.stats().watchdog_trips == 1);

  const TimeNs close_started = clock.now();
  camera.close();
  MESSAGE("close() of the dead camera took " << ms_from_ns(clock.now() - close_started) << " ms");

  // While the camera is still gone, open() says so and leaves the object closed.
  s = camera.open();
  CHECK(s.code == IoCode::unavailable);
  CHECK(s.message.find("no camera with id 'Aravis-Fake-CELLT1' found") == 0);
  CHECK(camera.grab(frame, ns_from_ms(10)).code == IoCode::not_open);

  // The fault clears: the same object opens the camera again and streams.
  fake.start();
  s = open_when_ready(camera);
  REQUIRE_MESSAGE(s.ok(), s.message);
  grab_good_frames(camera, clock, 20);
  const CameraStats stats = camera.stats();
  CHECK(stats.opens == 2);
  CHECK(stats.frames_delivered >= 170);
  camera.close();
  CHECK(camera.grab(frame, ns_from_ms(10)).code == IoCode::not_open);
}

TEST_CASE("aravis_camera_never_delivers_an_incomplete_buffer") {
  SKIP_WITHOUT_PRIVATE_NETWORK();
  FakeCamera fake({"-r", "20"});  // the fake camera drops 2 % of its stream packets
  plc_io::SteadyClock clock;
  AravisCameraConfig config = fake_camera_config();
  config.frame_timeout = ns_from_ms(2000);
  AravisCamera camera(config, clock);
  const IoStatus s = open_when_ready(camera);
  REQUIRE_MESSAGE(s.ok(), s.message);
  // Buffers are reused: a partly filled one would hold pieces of an older frame and break the ramp.
  int delivered = 0;
  int corrupt = 0;
  const TimeNs stop_at = clock.now() + ns_from_ms(1500);
  while (clock.now() < stop_at) {
    Frame frame;
    const IoStatus g = camera.grab(frame, ns_from_ms(200));
    corrupt += is_corrupt_frame(g);
    if (!g.ok()) continue;
    ++delivered;
    CHECK(is_fake_ramp(frame.image));
  }
  const CameraStats stats = camera.stats();
  const AravisCamera::BufferFailures failures = camera.buffer_failures();
  MESSAGE(delivered << " complete frames delivered, " << failures.missing_packets
                    << " with missing packets and " << failures.timeout
                    << " timed out returned as corrupt; packets resent " << stats.packets_resent);
  CHECK(delivered > 0);
  CHECK(stats.frames_delivered == static_cast<std::uint64_t>(delivered));
  CHECK(stats.frames_corrupt == static_cast<std::uint64_t>(corrupt));
  CHECK(failures.missing_packets + failures.timeout + failures.late == stats.frames_corrupt);
  CHECK(failures.wrong_format == 0);  // incomplete buffers never even reach the format check
}

// Frames stamped from the camera's own clock: test_aravis_fake_camera, where the test sets that
// clock (this fake camera's clock is the host's, and under load it skips frame slots).

TEST_CASE("a_killed_camera_is_reported_within_the_watchdog_and_reconnected_by_itself") {
  SKIP_WITHOUT_PRIVATE_NETWORK();
  FakeCamera fake;
  plc_io::SteadyClock clock;
  const AravisCameraConfig config = fake_camera_config();
  ReconnectPolicy policy;
  policy.reopen_after_silence = config.frame_timeout;
  policy.first_delay = ns_from_ms(100);
  policy.max_delay = ns_from_ms(1000);
  ReconnectingCamera camera(std::make_unique<AravisCamera>(config, clock), policy);
  REQUIRE_MESSAGE(open_when_ready(camera).ok(), "the fake camera did not appear");
  grab_good_frames(camera, clock, 20);

  fake.kill();
  const TimeNs killed_at = clock.now();
  Frame frame;
  IoStatus s;
  // Grabs shorter than the watchdog time out plainly first; the watchdog then names the silence.
  bool silent = false;
  for (int i = 0; i < 40 && !silent; ++i) {
    s = camera.grab(frame, ns_from_ms(100));
    silent = s.code == IoCode::timeout && s.message.find("silent") != std::string::npos;
  }
  const TimeNs noticed = clock.now() - killed_at;
  MESSAGE("loss reported " << ms_from_ns(noticed) << " ms after the kill: " << s.message);
  CHECK(s.code == IoCode::timeout);
  CHECK(s.message.find("camera 'Aravis-Fake-CELLT1' silent for") == 0);
  CHECK(noticed < config.frame_timeout + ns_from_ms(700));
  // While it is gone, grab() keeps answering within its timeout, saying so.
  const TimeNs before = clock.now();
  s = camera.grab(frame, ns_from_ms(100));
  CHECK(s.code == IoCode::unavailable);
  CHECK(s.message.find("camera 'aravis:Aravis-Fake-CELLT1' is down") == 0);
  CHECK(clock.now() - before < ns_from_ms(600));

  fake.start();
  const TimeNs restarted_at = clock.now();
  int grabs = 0;
  while (!camera.grab(frame, ns_from_ms(200)).ok() && grabs < 200) ++grabs;
  MESSAGE("frames again " << ms_from_ns(clock.now() - restarted_at) << " ms after the restart, "
                          << camera.stats().reconnect_attempts << " reopen attempt(s)");
  REQUIRE(camera.streaming());
  grab_good_frames(camera, clock, 20);
  const CameraStats stats = camera.stats();
  CHECK(stats.reconnects == 1);
  CHECK(stats.opens == 2);
}
