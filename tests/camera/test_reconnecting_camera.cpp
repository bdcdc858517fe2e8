// ReconnectingCamera around a scripted camera: when it is lost or silent, it is closed and
// reopened off the caller's thread with growing delays, grab() says unavailable meanwhile, and
// frames flow again once it is back. (The same against a real GigE camera process that is killed
// and restarted: test_aravis_camera.)
#include <doctest/doctest.h>

#include <atomic>
#include <chrono>
#include <deque>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "cell/camera/reconnecting_camera.hpp"

using namespace cell::camera;
using plc_io::IoCode;
using plc_io::IoStatus;
using plc_io::ns_from_ms;
using plc_io::TimeNs;
using Steady = std::chrono::steady_clock;

namespace {

// A camera whose open() and grab() results come from scripts, used from two threads in turn.
struct Script {
  std::mutex mutex;
  std::deque<IoStatus> opens;  // results of the next open() calls; empty: success
  bool alive = true;           // grab() gives frames; else `fault`
  IoStatus fault = IoStatus::fail(IoCode::unavailable, "cable pulled");
  std::vector<Steady::time_point> open_times;
  std::vector<std::thread::id> open_threads;
  int closes = 0;
  std::uint64_t sequence = 0;
};

class ScriptedCamera final : public Camera {
 public:
  explicit ScriptedCamera(Script& s) : s_(s) {}
  std::string name() const override { return "scripted"; }
  IoStatus open() override {
    std::lock_guard lock(s_.mutex);
    s_.open_times.push_back(Steady::now());
    s_.open_threads.push_back(std::this_thread::get_id());
    if (s_.opens.empty()) return {};
    IoStatus r = s_.opens.front();
    s_.opens.pop_front();
    return r;
  }
  void close() override {
    std::lock_guard lock(s_.mutex);
    ++s_.closes;
  }
  CameraInfo info() const override { return {4, 3, 50.0}; }
  IoStatus grab(Frame& out, TimeNs timeout) override {
    std::unique_lock lock(s_.mutex);
    if (!s_.alive) {
      const IoStatus f = s_.fault;
      lock.unlock();
      if (f.code == IoCode::timeout) std::this_thread::sleep_for(std::chrono::nanoseconds(timeout));
      return f;
    }
    out.image = cv::Mat(3, 4, CV_8UC1, cv::Scalar(7));
    out.sequence = s_.sequence++;
    return {};
  }
  CameraStats stats() const override {
    CameraStats c;
    c.connected = true;
    c.frames_delivered = 99;
    return c;
  }

 private:
  Script& s_;
};

ReconnectPolicy quick_policy() {
  ReconnectPolicy p;
  p.reopen_after_silence = ns_from_ms(60);
  p.first_delay = ns_from_ms(5);
  p.max_delay = ns_from_ms(40);
  return p;
}

// Grabs until a frame comes or `limit` grabs were made; returns the grabs it took.
int grab_until_frame(ReconnectingCamera& camera, int limit, IoStatus& last) {
  for (int i = 1; i <= limit; ++i) {
    Frame f;
    last = camera.grab(f, ns_from_ms(20));
    if (last.ok()) return i;
  }
  return -1;
}

}  // namespace

TEST_CASE("a_lost_camera_is_reopened_in_the_background_with_growing_delays") {
  Script script;
  ReconnectingCamera camera(std::make_unique<ScriptedCamera>(script), quick_policy());
  REQUIRE(camera.open().ok());
  Frame frame;
  REQUIRE(camera.grab(frame, ns_from_ms(20)).ok());
  CHECK(camera.stats().frames_delivered == 99);  // the camera's own figures come through

  {
    std::lock_guard lock(script.mutex);
    script.alive = false;
    for (int i = 0; i < 4; ++i)
      script.opens.push_back(IoStatus::fail(IoCode::unavailable, "no camera with id 'x' found"));
  }
  IoStatus s = camera.grab(frame, ns_from_ms(20));
  CHECK(s.code == IoCode::unavailable);
  CHECK(s.message == "cable pulled");
  // The camera stays down for four attempts; grab() keeps answering within its timeout.
  s = camera.grab(frame, ns_from_ms(1));
  CHECK(s.code == IoCode::unavailable);
  CHECK(s.message.find("camera 'scripted' is down (cable pulled); reconnecting") == 0);
  {
    std::lock_guard lock(script.mutex);
    script.alive = true;
  }
  const int grabs = grab_until_frame(camera, 500, s);
  REQUIRE_MESSAGE(grabs > 0, s.message);
  CHECK(camera.streaming());

  std::lock_guard lock(script.mutex);
  REQUIRE(script.open_times.size() == 6);  // the first open, four refusals, one success
  CHECK(script.closes >= 1);               // closed before it was reopened
  for (std::size_t i = 1; i < script.open_threads.size(); ++i)
    CHECK(script.open_threads[i] != std::this_thread::get_id());  // never on the caller's thread
  // Each wait is at least the backoff: 5, 10, 20, 40, 40 ms.
  const std::vector<int> delays_ms = {5, 10, 20, 40, 40};
  for (std::size_t i = 0; i + 2 < script.open_times.size(); ++i) {
    CAPTURE(i);
    CHECK(script.open_times[i + 2] - script.open_times[i + 1] >= std::chrono::milliseconds(delays_ms[i + 1]));
  }
  const CameraStats stats = camera.stats();
  CHECK(stats.reconnects == 1);
  CHECK(stats.reconnect_attempts == 5);
}

TEST_CASE("a_silent_camera_is_reopened_after_the_silence_limit_not_at_its_first_timeout") {
  Script script;
  ReconnectingCamera camera(std::make_unique<ScriptedCamera>(script), quick_policy());
  REQUIRE(camera.open().ok());
  {
    std::lock_guard lock(script.mutex);
    script.alive = false;
    script.fault = IoStatus::fail(IoCode::timeout, "camera 'scripted' silent for 20 ms");
  }
  Frame frame;
  // 20 ms grabs: the first two stay under the 60 ms silence limit and reconnect nothing.
  CHECK(camera.grab(frame, ns_from_ms(20)).code == IoCode::timeout);
  CHECK(camera.streaming());
  int grabs = 0;
  while (camera.streaming() && grabs < 100) {
    camera.grab(frame, ns_from_ms(20));
    ++grabs;
  }
  CHECK_FALSE(camera.streaming());
  {
    std::lock_guard lock(script.mutex);
    script.alive = true;
  }
  IoStatus s;
  REQUIRE_MESSAGE(grab_until_frame(camera, 500, s) > 0, s.message);
  CHECK(camera.stats().reconnects == 1);
}

TEST_CASE("a_camera_absent_at_start_is_found_later_and_a_misconfigured_one_is_not_retried") {
  Script script;
  script.opens.push_back(IoStatus::fail(IoCode::unavailable, "no camera found on any interface"));
  ReconnectingCamera camera(std::make_unique<ScriptedCamera>(script), quick_policy());
  CHECK(camera.open().code == IoCode::unavailable);
  IoStatus s;
  REQUIRE_MESSAGE(grab_until_frame(camera, 500, s) > 0, s.message);

  Script bad;
  bad.opens.push_back(IoStatus::fail(IoCode::config, "gain 50 dB is outside its range"));
  ReconnectingCamera misconfigured(std::make_unique<ScriptedCamera>(bad), quick_policy());
  CHECK(misconfigured.open().code == IoCode::config);
  Frame frame;
  CHECK(misconfigured.grab(frame, ns_from_ms(5)).code == IoCode::not_open);
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  std::lock_guard lock(bad.mutex);
  CHECK(bad.open_times.size() == 1);
}

TEST_CASE("closing_stops_the_reconnection") {
  Script script;
  for (int i = 0; i < 1000; ++i) script.opens.push_back(IoStatus::fail(IoCode::unavailable, "gone"));
  ReconnectingCamera camera(std::make_unique<ScriptedCamera>(script), quick_policy());
  CHECK(camera.open().code == IoCode::unavailable);
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  camera.close();
  std::size_t attempts = 0;
  {
    std::lock_guard lock(script.mutex);
    attempts = script.open_times.size();
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(60));
  std::lock_guard lock(script.mutex);
  CHECK(script.open_times.size() == attempts);
  Frame frame;
  CHECK(camera.grab(frame, 0).code == IoCode::not_open);
}

TEST_CASE("a_reconnect_policy_is_checked") {
  ReconnectPolicy p;
  CHECK(check_config(p).empty());
  p.reopen_after_silence = 0;
  CHECK(check_config(p) == "reopen_after_silence: expected > 0 ms");
  p = {};
  p.max_delay = p.first_delay - 1;
  CHECK(check_config(p) == "max_delay: expected >= first_delay");
}
