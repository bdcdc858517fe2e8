#include "plc_io/pan_tilt_maestro.hpp"

#include <algorithm>
#include <cmath>

namespace plc_io {
namespace maestro {

std::array<std::uint8_t, 4> command(std::uint8_t op, int channel, int value) {
  const int v = std::clamp(value, 0, kMaxValue);
  return {op, static_cast<std::uint8_t>(channel), static_cast<std::uint8_t>(v & 0x7F),
          static_cast<std::uint8_t>((v >> 7) & 0x7F)};
}

namespace {
double us_per_deg(const ServoAxis& a) {
  return std::abs((a.max_us - a.min_us) / (a.deg_at_max_us - a.deg_at_min_us));
}
}  // namespace

int speed_units(const ServoAxis& a, double deg_s) {
  if (!(deg_s > 0)) return 0;  // unlimited
  // (0.25 us) per 10 ms: us/s x 4 x 0.01.
  return std::clamp(static_cast<int>(std::lround(deg_s * us_per_deg(a) * 0.04)), 1, kMaxValue);
}

int acceleration_units(const ServoAxis& a, double deg_s2) {
  if (!(deg_s2 > 0)) return 0;
  // (0.25 us) per 10 ms per 80 ms: us/s^2 x 4 x 0.01 x 0.08.
  return std::clamp(static_cast<int>(std::lround(deg_s2 * us_per_deg(a) * 0.0032)), 1, kMaxAcceleration);
}

}  // namespace maestro

std::string validate(const MaestroConfig& c) {
  if (c.device.empty()) return "device: a serial device path is required";
  if (!termios_speed(c.baud)) return "baud: " + std::to_string(c.baud) + " is not a serial rate";
  if (auto why = validate(c.pan, "pan"); !why.empty()) return why;
  if (auto why = validate(c.tilt, "tilt"); !why.empty()) return why;
  if (c.pan.channel == c.tilt.channel) return "pan.channel/tilt.channel: two different channels";
  if (!servo_limits(c.limits, c.pan, c.tilt).contains(c.park)) return "park: within the limits";
  if (!(c.reply_timeout_ms >= 1 && c.reply_timeout_ms <= 10000)) return "reply_timeout_ms: 1..10000";
  return "";
}

MaestroHead::MaestroHead(MaestroConfig config)
    : config_(std::move(config)), limits_(servo_limits(config_.limits, config_.pan, config_.tilt)) {}

IoStatus MaestroHead::send(const std::array<std::uint8_t, 4>& bytes) {
  if (!port_.is_open()) return IoStatus::fail(IoCode::not_open, name() + ": not open");
  return port_.write_all(bytes.data(), bytes.size(), ns_from_ms(config_.reply_timeout_ms));
}

IoStatus MaestroHead::open() {
  if (const std::string why = validate(config_); !why.empty())
    return IoStatus::fail(IoCode::config, name() + ": " + why);
  if (auto st = port_.open(config_.device, config_.baud); !st.ok()) return st;
  sent_pan_speed_ = sent_tilt_speed_ = -1;
  for (const ServoAxis* a : {&config_.pan, &config_.tilt}) {
    const int acc = maestro::acceleration_units(*a, limits_.max_accel_deg_s2);
    if (auto st = send(maestro::command(maestro::kSetAcceleration, a->channel, acc)); !st.ok()) return st;
  }
  if (auto st = command(0, {config_.park, 0.0, 0.0}); !st.ok()) return st;
  PanTiltPose p;
  return pose(0, p);
}

IoStatus MaestroHead::set_axis(const ServoAxis& a, double deg, double speed_deg_s, int& sent_speed) {
  const double us = a.us_from_deg(deg);
  if (!a.reaches(deg))
    return IoStatus::fail(IoCode::config, name() + ": " + std::to_string(deg) + " deg needs " +
                                              std::to_string(us) + " us, beyond channel " +
                                              std::to_string(a.channel) + "'s calibrated end points");
  const double capped = speed_deg_s > 0 ? std::min(speed_deg_s, limits_.max_speed_deg_s)
                                        : limits_.max_speed_deg_s;
  const int speed = maestro::speed_units(a, capped);
  if (speed != sent_speed) {
    if (auto st = send(maestro::command(maestro::kSetSpeed, a.channel, speed)); !st.ok()) return st;
    sent_speed = speed;
  }
  const int quarter_us = static_cast<int>(std::lround(us * 4.0));
  return send(maestro::command(maestro::kSetTarget, a.channel, quarter_us));
}

IoStatus MaestroHead::command(TimeNs, const PanTiltCommand& c) {
  if (!limits_.contains(c.target))
    return IoStatus::fail(IoCode::config, name() + ": target outside the head's limits");
  if (auto st = set_axis(config_.pan, c.target.pan_deg, c.pan_speed_deg_s, sent_pan_speed_); !st.ok())
    return st;
  return set_axis(config_.tilt, c.target.tilt_deg, c.tilt_speed_deg_s, sent_tilt_speed_);
}

IoStatus MaestroHead::position(const ServoAxis& a, double& deg) {
  port_.drop_input();
  const std::uint8_t q[2] = {maestro::kGetPosition, static_cast<std::uint8_t>(a.channel)};
  if (!port_.is_open()) return IoStatus::fail(IoCode::not_open, name() + ": not open");
  if (auto st = port_.write_all(q, 2, ns_from_ms(config_.reply_timeout_ms)); !st.ok()) return st;
  std::uint8_t r[2];
  if (auto st = port_.read_exact(r, 2, ns_from_ms(config_.reply_timeout_ms)); !st.ok())
    return IoStatus::fail(st.code, name() + ": get position of channel " + std::to_string(a.channel) +
                                       ": " + st.message);
  const int quarter_us = r[0] | (r[1] << 8);
  if (quarter_us == 0)  // the channel sends no pulses (switched off by the controller)
    return IoStatus::fail(IoCode::hardware, name() + ": channel " + std::to_string(a.channel) +
                                                " sends no pulse");
  deg = a.deg_from_us(quarter_us / 4.0);
  return IoStatus::success();
}

IoStatus MaestroHead::pose(TimeNs, PanTiltPose& out) {
  PanTiltPose p;
  if (auto st = position(config_.pan, p.pan_deg); !st.ok()) return st;
  if (auto st = position(config_.tilt, p.tilt_deg); !st.ok()) return st;
  out = p;
  return IoStatus::success();
}

}  // namespace plc_io
