#include "plc_io/pan_tilt_pwm.hpp"

#include <fcntl.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>

namespace plc_io {
namespace {

namespace fs = std::filesystem;

IoStatus write_text(const std::string& path, const std::string& text) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_TRUNC | O_CLOEXEC);  // sysfs ignores O_TRUNC
  if (fd < 0) return IoStatus::fail(IoCode::hardware, path + ": " + std::strerror(errno));
  const ssize_t w = ::write(fd, text.data(), text.size());
  const int err = errno;
  ::close(fd);
  if (w != static_cast<ssize_t>(text.size()))
    return IoStatus::fail(IoCode::hardware, path + ": write \"" + text + "\": " + std::strerror(err));
  return IoStatus::success();
}

std::string ns_text(double ns) { return std::to_string(std::llround(ns)); }

}  // namespace

std::string validate(const PwmServoConfig& c) {
  if (c.chip.empty()) return "chip: a pwmchip directory is required";
  if (auto why = validate(c.pan, "pan"); !why.empty()) return why;
  if (auto why = validate(c.tilt, "tilt"); !why.empty()) return why;
  if (c.pan.channel == c.tilt.channel) return "pan.channel/tilt.channel: two different channels";
  if (!(c.period_ns >= 2.5e6 && c.period_ns <= 1e8)) return "period_ns: 2500000..100000000 (10-400 Hz)";
  if (!(c.export_timeout_ms >= 0 && c.export_timeout_ms <= 10000)) return "export_timeout_ms: 0..10000";
  if (!servo_limits(c.limits, c.pan, c.tilt).contains(c.park)) return "park: within the limits";
  return "";
}

PwmServoHead::PwmServoHead(PwmServoConfig config)
    : config_(std::move(config)), limits_(servo_limits(config_.limits, config_.pan, config_.tilt)) {}

std::string PwmServoHead::channel_dir(const ServoAxis& a) const {
  return config_.chip + "/pwm" + std::to_string(a.channel);
}

IoStatus PwmServoHead::export_channel(const ServoAxis& a) {
  const std::string dir = channel_dir(a);
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {  // exporting an exported channel fails (EBUSY): only if absent
    if (auto st = write_text(config_.chip + "/export", std::to_string(a.channel)); !st.ok()) return st;
  }
  // The kernel makes pwmN/ at once; udev may still be giving it its permissions.
  const int tries = static_cast<int>(config_.export_timeout_ms / 10.0) + 1;
  for (int i = 0; i < tries; ++i) {
    if (::access((dir + "/enable").c_str(), W_OK) == 0) return IoStatus::success();
    const timespec ten_ms{0, 10'000'000};
    ::nanosleep(&ten_ms, nullptr);
  }
  return IoStatus::fail(IoCode::unavailable, dir + ": not there (or not writable) after export");
}

IoStatus PwmServoHead::write_duty(const ServoAxis& a, double deg) {
  if (!a.reaches(deg))
    return IoStatus::fail(IoCode::config, name() + ": " + std::to_string(deg) + " deg needs " +
                                              std::to_string(a.us_from_deg(deg)) +
                                              " us, beyond pwm" + std::to_string(a.channel) +
                                              "'s calibrated end points");
  return write_text(channel_dir(a) + "/duty_cycle", ns_text(a.us_from_deg(deg) * 1000.0));
}

IoStatus PwmServoHead::open() {
  if (const std::string why = validate(config_); !why.empty())
    return IoStatus::fail(IoCode::config, name() + ": " + why);
  const PanTiltPose park = config_.park;
  for (const ServoAxis* a : {&config_.pan, &config_.tilt}) {
    if (auto st = export_channel(*a); !st.ok()) return st;
    // A duty cycle above the old period is refused: disable, period, then duty.
    const std::string dir = channel_dir(*a);
    if (auto st = write_text(dir + "/enable", "0"); !st.ok()) return st;
    if (auto st = write_text(dir + "/period", ns_text(config_.period_ns)); !st.ok()) return st;
    if (auto st = write_duty(*a, a == &config_.pan ? park.pan_deg : park.tilt_deg); !st.ok()) return st;
    if (auto st = write_text(dir + "/enable", "1"); !st.ok()) return st;
  }
  pan_.place(park.pan_deg);
  tilt_.place(park.tilt_deg);
  open_ = true;
  return IoStatus::success();
}

void PwmServoHead::close() {
  if (!open_) return;
  for (const ServoAxis* a : {&config_.pan, &config_.tilt}) (void)write_text(channel_dir(*a) + "/enable", "0");
  open_ = false;
}

IoStatus PwmServoHead::command(TimeNs now, const PanTiltCommand& c) {
  if (!open_) return IoStatus::fail(IoCode::not_open, name() + ": not open");
  if (!limits_.contains(c.target))
    return IoStatus::fail(IoCode::config, name() + ": target outside the head's limits");
  if (auto st = write_duty(config_.pan, c.target.pan_deg); !st.ok()) return st;
  if (auto st = write_duty(config_.tilt, c.target.tilt_deg); !st.ok()) return st;
  // A servo has no speed input: it slews at its own rate.
  pan_.start(now, c.target.pan_deg, config_.pan.speed_deg_s);
  tilt_.start(now, c.target.tilt_deg, config_.tilt.speed_deg_s);
  return IoStatus::success();
}

IoStatus PwmServoHead::pose(TimeNs now, PanTiltPose& out) {
  if (!open_) return IoStatus::fail(IoCode::not_open, name() + ": not open");
  out = {pan_.at(now), tilt_.at(now)};
  return IoStatus::success();
}

}  // namespace plc_io
