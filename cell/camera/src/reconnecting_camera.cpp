#include "cell/camera/reconnecting_camera.hpp"

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <stdexcept>
#include <thread>
#include <utility>

#include <fmt/format.h>

#include "camera_log.hpp"

namespace cell::camera {

using plc_io::IoCode;
using plc_io::IoStatus;
using plc_io::TimeNs;
using Steady = std::chrono::steady_clock;

std::string check_config(const ReconnectPolicy& p) {
  if (p.reopen_after_silence <= 0) return "reopen_after_silence: expected > 0 ms";
  if (p.first_delay < 0) return "first_delay: expected >= 0 ms";
  if (p.max_delay < p.first_delay) return "max_delay: expected >= first_delay";
  return {};
}

struct ReconnectingCamera::Impl {
  // Until the camera has been opened, its info is what it was configured with (a camera absent at
  // start-up still has a frame rate the loop's watchdog can count in).
  Impl(std::unique_ptr<Camera> c, ReconnectPolicy p) : camera(std::move(c)), policy(p), info(camera->info()) {}

  enum class State { closed, streaming, reconnecting };

  std::unique_ptr<Camera> camera;
  ReconnectPolicy policy;
  std::thread worker;

  mutable std::mutex mutex;
  std::condition_variable changed;
  State state = State::closed;
  bool stopping = false;
  Steady::time_point last_good{};  // caller's thread, while streaming
  std::string fault;               // why the camera is being reconnected
  IoStatus last_attempt;           // the last reopen's result
  CameraStats cached;
  CameraInfo info;
  std::uint64_t reconnects = 0;
  std::uint64_t attempts = 0;

  void start_worker();
  void run();
  bool reopen_once(std::unique_lock<std::mutex>& lock);
  void begin_reconnect(const IoStatus& why);
  IoStatus down_status() const;
  bool wait_streaming(std::unique_lock<std::mutex>& lock, TimeNs timeout);
};

void ReconnectingCamera::Impl::start_worker() {
  if (!worker.joinable()) worker = std::thread([this] { run(); });
}

// One reopen, with the lock released around the camera's (slow) open().
bool ReconnectingCamera::Impl::reopen_once(std::unique_lock<std::mutex>& lock) {
  ++attempts;
  lock.unlock();
  const IoStatus s = camera->open();
  const CameraStats st = camera->stats();
  const CameraInfo in = s.ok() ? camera->info() : CameraInfo{};
  lock.lock();
  cached = st;
  last_attempt = s;
  if (!s.ok()) {
    camera_log().warn("camera '{}': reopen attempt {} failed: {}", camera->name(), attempts,
                      s.message);
    return false;
  }
  info = in;
  ++reconnects;
  state = State::streaming;
  last_good = Steady::now();
  camera_log().info("camera '{}': streaming again after {} attempt(s)", camera->name(), attempts);
  changed.notify_all();
  return true;
}

void ReconnectingCamera::Impl::run() {
  std::unique_lock lock(mutex);
  for (;;) {
    changed.wait(lock, [this] { return stopping || state == State::reconnecting; });
    if (stopping) return;
    lock.unlock();
    camera->close();  // may block for seconds on a camera that is gone
    lock.lock();
    auto delay = std::chrono::nanoseconds(policy.first_delay);
    while (!stopping && state == State::reconnecting) {
      if (changed.wait_for(lock, delay, [this] { return stopping; })) return;
      if (reopen_once(lock)) break;
      delay = std::min(delay * 2, std::chrono::nanoseconds(policy.max_delay));
    }
  }
}

void ReconnectingCamera::Impl::begin_reconnect(const IoStatus& why) {
  std::lock_guard lock(mutex);
  fault = why.message;
  state = State::reconnecting;
  camera_log().error("camera '{}': lost ({}); reconnecting", camera->name(), why.message);
  changed.notify_all();
}

IoStatus ReconnectingCamera::Impl::down_status() const {
  std::string why = fmt::format("camera '{}' is down ({}); reconnecting", camera->name(), fault);
  if (attempts > 0 && !last_attempt.ok())
    why += fmt::format(", {} attempt(s), last: {}", attempts, last_attempt.message);
  return IoStatus::fail(IoCode::unavailable, why);
}

bool ReconnectingCamera::Impl::wait_streaming(std::unique_lock<std::mutex>& lock, TimeNs timeout) {
  return changed.wait_for(lock, std::chrono::nanoseconds(std::max<TimeNs>(0, timeout)),
                          [this] { return state == State::streaming || stopping; }) &&
         state == State::streaming;
}

ReconnectingCamera::ReconnectingCamera(std::unique_ptr<Camera> camera, ReconnectPolicy policy) {
  if (!camera) throw std::invalid_argument("ReconnectingCamera: no camera");
  if (const std::string problem = check_config(policy); !problem.empty())
    throw std::invalid_argument("camera.reconnect." + problem);
  impl_ = std::make_unique<Impl>(std::move(camera), policy);
}

ReconnectingCamera::~ReconnectingCamera() { close(); }

std::string ReconnectingCamera::name() const { return impl_->camera->name(); }

IoStatus ReconnectingCamera::open() {
  Impl& m = *impl_;
  close();
  const IoStatus s = m.camera->open();
  std::lock_guard lock(m.mutex);
  m.stopping = false;
  m.cached = m.camera->stats();
  if (s.ok()) {
    m.info = m.camera->info();
    m.state = Impl::State::streaming;
    m.last_good = Steady::now();
  } else if (s.code != IoCode::config) {
    m.fault = s.message;
    m.last_attempt = s;
    m.state = Impl::State::reconnecting;
  }
  if (m.state != Impl::State::closed) m.start_worker();
  m.changed.notify_all();
  return s;
}

void ReconnectingCamera::close() {
  Impl& m = *impl_;
  {
    std::lock_guard lock(m.mutex);
    m.stopping = true;
  }
  m.changed.notify_all();
  if (m.worker.joinable()) m.worker.join();
  m.camera->close();
  std::lock_guard lock(m.mutex);
  m.state = Impl::State::closed;
}

CameraInfo ReconnectingCamera::info() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->info;
}

bool ReconnectingCamera::at_end() const {
  return streaming() && impl_->camera->at_end();
}

bool ReconnectingCamera::streaming() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->state == Impl::State::streaming;
}

CameraStats ReconnectingCamera::stats() const {
  std::lock_guard lock(impl_->mutex);
  CameraStats s = impl_->cached;
  s.reconnects = impl_->reconnects;
  s.reconnect_attempts = impl_->attempts;
  s.connected = impl_->state == Impl::State::streaming && s.connected;
  return s;
}

IoStatus ReconnectingCamera::software_trigger() {
  if (!streaming()) {
    std::lock_guard lock(impl_->mutex);
    return impl_->down_status();
  }
  return impl_->camera->software_trigger();
}

IoStatus ReconnectingCamera::grab(Frame& out, TimeNs timeout) {
  Impl& m = *impl_;
  const auto started = Steady::now();
  {
    std::unique_lock lock(m.mutex);
    if (m.state == Impl::State::closed)
      return IoStatus::fail(IoCode::not_open, fmt::format("camera '{}': not open", m.camera->name()));
    if (m.state == Impl::State::reconnecting && !m.wait_streaming(lock, timeout))
      return m.down_status();
  }
  const TimeNs spent = std::chrono::duration_cast<std::chrono::nanoseconds>(Steady::now() - started).count();
  const IoStatus s = m.camera->grab(out, std::max<TimeNs>(0, timeout - spent));
  const auto now = Steady::now();
  TimeNs silent = 0;
  {
    std::lock_guard lock(m.mutex);
    m.cached = m.camera->stats();
    if (s.ok()) m.last_good = now;
    silent = std::chrono::duration_cast<std::chrono::nanoseconds>(now - m.last_good).count();
  }
  if (s.ok() || s.code == IoCode::end_of_stream || s.code == IoCode::config) return s;
  if (s.code == IoCode::unavailable || s.code == IoCode::not_open ||
      silent >= m.policy.reopen_after_silence)
    m.begin_reconnect(s);
  return s;
}

}  // namespace cell::camera
