#include "plc_io/gpio.hpp"

#include <gpiod.h>
#include <poll.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <utility>

namespace plc_io {
namespace {
constexpr const char* consumer_name = "cell";
constexpr int event_poll_ms = 50;  // how often the event threads look at their stop flag

std::string sys_error() { return std::strerror(errno); }
}  // namespace

std::string validate(const GpioLineConfig& c) {
  if (c.chip.empty()) return "chip: expected a gpiochip name, path, label or number";
  return "";
}

std::string validate(const GpioQuadratureConfig& c) {
  if (c.chip.empty()) return "chip: expected a gpiochip name, path, label or number";
  if (c.line_a == c.line_b) return "line_b: expected a line other than line_a";
  if (!(c.mm_per_count > 0)) return "mm_per_count: expected a positive number";
  if (c.speed_window_ns <= 0) return "speed_window_ms: expected a positive number";
  if (c.sample_period_ns <= 0) return "sample_period_ms: expected a positive number";
  return "";
}

// ---- GpioLine ----

IoStatus GpioLine::open_line(const std::string& chip, unsigned line) {
  release();
  chip_ = gpiod_chip_open_lookup(chip.c_str());
  if (!chip_) return IoStatus::fail(IoCode::unavailable, "gpio chip '" + chip + "': " + sys_error());
  const unsigned n = gpiod_chip_num_lines(chip_);
  if (line >= n) {
    release();
    return IoStatus::fail(IoCode::config, "gpio chip '" + chip + "' has " + std::to_string(n) +
                                              " lines; line " + std::to_string(line) + " does not exist");
  }
  line_ = gpiod_chip_get_line(chip_, line);
  if (!line_) {
    release();
    return IoStatus::fail(IoCode::unavailable, "gpio chip '" + chip + "' line " + std::to_string(line) + ": " + sys_error());
  }
  return IoStatus::success();
}

IoStatus GpioLine::request_output(const GpioLineConfig& c, const char* consumer, int initial) {
  if (auto st = open_line(c.chip, c.line); !st.ok()) return st;
  const int flags = c.active_low ? GPIOD_LINE_REQUEST_FLAG_ACTIVE_LOW : 0;
  if (gpiod_line_request_output_flags(line_, consumer, flags, initial) != 0) {
    const auto why = sys_error();
    release();
    return IoStatus::fail(IoCode::unavailable, "gpio " + c.chip + ":" + std::to_string(c.line) +
                                                   " request as output: " + why + " (in use?)");
  }
  return IoStatus::success();
}

IoStatus GpioLine::request_edges(const std::string& chip, unsigned line, bool, const char* consumer) {
  if (auto st = open_line(chip, line); !st.ok()) return st;
  // Requested without the active-low flag: edge types stay physical; callers interpret them.
  if (gpiod_line_request_both_edges_events(line_, consumer) != 0) {
    const auto why = sys_error();
    release();
    return IoStatus::fail(IoCode::unavailable, "gpio " + chip + ":" + std::to_string(line) +
                                                   " request edge events: " + why);
  }
  return IoStatus::success();
}

void GpioLine::release() {
  if (line_) gpiod_line_release(line_);
  line_ = nullptr;
  if (chip_) gpiod_chip_close(chip_);
  chip_ = nullptr;
}

// ---- GpioRejectOutput ----

std::string GpioRejectOutput::name() const { return "gpio " + config_.chip + ":" + std::to_string(config_.line); }

IoStatus GpioRejectOutput::open() {
  if (auto e = validate(config_); !e.empty()) return IoStatus::fail(IoCode::config, e);
  return line_.request_output(config_, consumer_name, levels_.resting ? 1 : 0);
}

void GpioRejectOutput::close() {
  if (line_.is_open()) gpiod_line_set_value(line_.get(), 0);  // de-energised: the safe level
  line_.release();
}

IoStatus GpioRejectOutput::pulse(TimeNs now, TimeNs length_ns) {
  if (!line_.is_open()) return IoStatus::fail(IoCode::not_open, name() + ": not open");
  if (gpiod_line_set_value(line_.get(), levels_.reject ? 1 : 0) != 0)
    return IoStatus::fail(IoCode::hardware, name() + ": set to reject: " + sys_error());
  clock_.sleep_until(now + length_ns);
  if (gpiod_line_set_value(line_.get(), levels_.resting ? 1 : 0) != 0)
    return IoStatus::fail(IoCode::hardware, name() + ": set back to rest: " + sys_error());
  return IoStatus::success();
}

// ---- GpioQuadratureEncoder ----

std::string GpioQuadratureEncoder::name() const {
  return "gpio quadrature " + config_.chip + ":" + std::to_string(config_.line_a) + "/" + std::to_string(config_.line_b);
}

IoStatus GpioQuadratureEncoder::open() {
  if (auto e = validate(config_); !e.empty()) return IoStatus::fail(IoCode::config, e);
  if (auto st = a_.request_edges(config_.chip, config_.line_a, false, consumer_name); !st.ok()) return st;
  if (auto st = b_.request_edges(config_.chip, config_.line_b, false, consumer_name); !st.ok()) {
    a_.release();
    return st;
  }
  {
    std::lock_guard lock(mutex_);
    decoder_.reset(gpiod_line_get_value(a_.get()) == 1, gpiod_line_get_value(b_.get()) == 1);
  }
  history_.clear();
  publish_sample();  // travel 0 at open, so a read right after open() is answered
  running_ = true;
  thread_ = std::thread([this] { run(); });
  return IoStatus::success();
}

void GpioQuadratureEncoder::close() {
  running_ = false;
  if (thread_.joinable()) thread_.join();
  a_.release();
  b_.release();
}

void GpioQuadratureEncoder::run() {
  pollfd fds[2] = {{gpiod_line_event_get_fd(a_.get()), POLLIN, 0}, {gpiod_line_event_get_fd(b_.get()), POLLIN, 0}};
  const int wait_ms = std::max(1, static_cast<int>(config_.sample_period_ns / 1'000'000));
  while (running_) {
    if (poll(fds, 2, wait_ms) > 0) {
      for (int i = 0; i < 2; ++i) {
        if (!(fds[i].revents & POLLIN)) continue;
        gpiod_line_event ev{};
        if (gpiod_line_event_read(i == 0 ? a_.get() : b_.get(), &ev) != 0) continue;
        std::lock_guard lock(mutex_);
        decoder_.on_line(i == 0, ev.event_type == GPIOD_LINE_EVENT_RISING_EDGE);
      }
    }
    publish_sample();  // after each batch of edges, and every wait when the belt stands still
  }
}

void GpioQuadratureEncoder::publish_sample() {
  BeltSample s;
  {
    std::lock_guard lock(mutex_);
    s.travel_mm = static_cast<double>(decoder_.count()) * config_.mm_per_count;
  }
  s.time = clock_.now();
  s.speed_mm_s = speed_.update(s.time, s.travel_mm);
  history_.add(s);
}

IoStatus GpioQuadratureEncoder::read_at(TimeNs t, BeltSample& out) {
  if (!running_) return IoStatus::fail(IoCode::not_open, name() + ": not open");
  auto st = history_.at(t, out);
  if (!st.ok()) st.message = name() + ": " + st.message;
  return st;
}

std::uint64_t GpioQuadratureEncoder::decode_errors() const {
  std::lock_guard lock(mutex_);
  return decoder_.errors();
}

// ---- GpioEdgeInput ----

std::string GpioEdgeInput::name() const { return "gpio input " + config_.chip + ":" + std::to_string(config_.line); }

IoStatus GpioEdgeInput::open() {
  if (auto e = validate(config_); !e.empty()) return IoStatus::fail(IoCode::config, e);
  if (auto st = line_.request_edges(config_.chip, config_.line, config_.active_low, consumer_name); !st.ok())
    return st;
  running_ = true;
  thread_ = std::thread([this] { run(); });
  return IoStatus::success();
}

void GpioEdgeInput::close() {
  running_ = false;
  if (thread_.joinable()) thread_.join();
  line_.release();
}

void GpioEdgeInput::run() {
  const int active = config_.active_low ? GPIOD_LINE_EVENT_FALLING_EDGE : GPIOD_LINE_EVENT_RISING_EDGE;
  pollfd fd{gpiod_line_event_get_fd(line_.get()), POLLIN, 0};
  while (running_) {
    if (::poll(&fd, 1, event_poll_ms) <= 0) continue;
    gpiod_line_event ev{};
    if (gpiod_line_event_read(line_.get(), &ev) != 0 || ev.event_type != active) continue;
    std::lock_guard lock(mutex_);
    edges_.push_back(clock_.now());  // the clock's time, a few microseconds after the edge
  }
}

IoStatus GpioEdgeInput::poll(TimeNs /*now*/, std::vector<TimeNs>& edges) {
  if (!line_.is_open()) return IoStatus::fail(IoCode::not_open, name() + ": not open");
  const auto taken = take_edges();
  edges.insert(edges.end(), taken.begin(), taken.end());
  return IoStatus::success();
}

std::vector<TimeNs> GpioEdgeInput::take_edges() {
  std::lock_guard lock(mutex_);
  return std::exchange(edges_, {});
}

}  // namespace plc_io
