#include "plc_io/pan_tilt_pelco_d.hpp"

#include <cmath>
#include <cstdio>

namespace plc_io {
namespace pelco_d {

std::uint8_t checksum(const Frame& f) {
  unsigned sum = 0;
  for (std::size_t i = 1; i <= 5; ++i) sum += f[i];  // bytes 2-6
  return static_cast<std::uint8_t>(sum & 0xFF);
}

Frame make(std::uint8_t address, std::uint8_t cmd1, std::uint8_t cmd2, std::uint8_t data1,
           std::uint8_t data2) {
  Frame f{kSync, address, cmd1, cmd2, data1, data2, 0};
  f[6] = checksum(f);
  return f;
}

int data_word(const Frame& f) { return (f[4] << 8) | f[5]; }

}  // namespace pelco_d

namespace {

using namespace pelco_d;

constexpr int kMaxSkippedBytes = 32;  // noise before a reply's sync byte that we wade through

std::string hex(std::uint8_t b) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "0x%02X", b);
  return buf;
}

double wrap180(double deg) {
  double d = std::fmod(deg, 360.0);
  if (d > 180.0) d -= 360.0;
  if (d <= -180.0) d += 360.0;
  return d;
}

}  // namespace

std::string validate(const PelcoDConfig& c) {
  if (c.device.empty()) return "device: a serial device path is required";
  if (!termios_speed(c.baud)) return "baud: " + std::to_string(c.baud) + " is not a serial rate";
  if (c.address < 1 || c.address > 255) return "address: 1..255";
  if (std::abs(c.pan_sign) != 1 || std::abs(c.tilt_sign) != 1) return "pan_sign/tilt_sign: 1 or -1";
  if (!(c.positioning_speed_deg_s > 0) || !(c.jog_max_speed_deg_s > 0))
    return "positioning_speed_deg_s/jog_max_speed_deg_s: > 0";
  if (!(c.reply_timeout_ms >= 1 && c.reply_timeout_ms <= 10000)) return "reply_timeout_ms: 1..10000";
  if (c.limits.pan_max_deg - c.limits.pan_min_deg >= 360.0) return "limits: pan range under 360 deg";
  if (c.limits.max_speed_deg_s > c.positioning_speed_deg_s)
    return "limits.max_speed_deg_s: at most positioning_speed_deg_s (the head goes no faster)";
  return "";
}

IoStatus PelcoDHead::open() {
  if (const std::string why = validate(config_); !why.empty())
    return IoStatus::fail(IoCode::config, name() + ": " + why);
  if (auto st = port_.open(config_.device, config_.baud); !st.ok()) return st;
  sent_pan_ = sent_tilt_ = -1;
  PanTiltPose p;
  return pose(0, p);
}

void PelcoDHead::close() {
  if (port_.is_open()) (void)stop();
  port_.close();
}

IoStatus PelcoDHead::send(const Frame& f) {
  if (!port_.is_open()) return IoStatus::fail(IoCode::not_open, name() + ": not open");
  return port_.write_all(f.data(), f.size(), ns_from_ms(config_.reply_timeout_ms));
}

int PelcoDHead::to_head(double deg, double zero, int sign) const {
  const long h = std::lround((sign * deg + zero) * 100.0);
  return static_cast<int>(((h % kHundredthsPerTurn) + kHundredthsPerTurn) % kHundredthsPerTurn);
}

IoStatus PelcoDHead::command(TimeNs, const PanTiltCommand& c) {
  if (!config_.limits.contains(c.target))
    return IoStatus::fail(IoCode::config, name() + ": target outside the head's limits");
  const int pan = to_head(c.target.pan_deg, config_.pan_zero_deg, config_.pan_sign);
  const int tilt = to_head(c.target.tilt_deg, config_.tilt_zero_deg, config_.tilt_sign);
  // Only what changed: the line runs at 9600 baud, 7 ms per frame.
  if (auto st = send_position(kSetPan, pan, sent_pan_); !st.ok()) return st;
  return send_position(kSetTilt, tilt, sent_tilt_);
}

IoStatus PelcoDHead::send_position(std::uint8_t cmd2, int hundredths, int& sent) {
  if (hundredths == sent) return IoStatus::success();
  const auto f = make(static_cast<std::uint8_t>(config_.address), 0x00, cmd2,
                      static_cast<std::uint8_t>(hundredths >> 8), static_cast<std::uint8_t>(hundredths & 0xFF));
  if (auto st = send(f); !st.ok()) return st;
  sent = hundredths;
  return IoStatus::success();
}

IoStatus PelcoDHead::jog(double pan_deg_s, double tilt_deg_s) {
  const auto byte = [&](double v) {
    const double k = std::min(std::abs(v) / config_.jog_max_speed_deg_s, 1.0);
    return static_cast<std::uint8_t>(std::lround(k * kMaxSpeed));
  };
  const double pan = pan_deg_s * config_.pan_sign, tilt = tilt_deg_s * config_.tilt_sign;
  std::uint8_t cmd2 = 0;
  if (byte(pan) > 0) cmd2 |= pan > 0 ? kRight : kLeft;
  if (byte(tilt) > 0) cmd2 |= tilt > 0 ? kUp : kDown;
  sent_pan_ = sent_tilt_ = -1;  // the head leaves its absolute positions
  return send(make(static_cast<std::uint8_t>(config_.address), 0x00, cmd2, byte(pan), byte(tilt)));
}

IoStatus PelcoDHead::stop() { return jog(0.0, 0.0); }

IoStatus PelcoDHead::query(std::uint8_t what, std::uint8_t reply, double zero, int sign, double& deg) {
  const auto addr = static_cast<std::uint8_t>(config_.address);
  port_.drop_input();  // a late reply to an earlier query must not answer this one
  if (auto st = send(make(addr, 0x00, what, 0, 0)); !st.ok()) return st;
  const TimeNs timeout = ns_from_ms(config_.reply_timeout_ms);
  Frame f{};
  for (int skipped = 0;; ++skipped) {
    if (auto st = port_.read_exact(f.data(), 1, timeout); !st.ok())
      return IoStatus::fail(st.code, name() + ": query " + hex(what) + ": " + st.message);
    if (f[0] == kSync) break;
    if (skipped == kMaxSkippedBytes)
      return IoStatus::fail(IoCode::protocol, name() + ": no sync byte in the reply to " + hex(what));
  }
  if (auto st = port_.read_exact(f.data() + 1, 6, timeout); !st.ok())
    return IoStatus::fail(st.code, name() + ": query " + hex(what) + ": " + st.message);
  if (checksum(f) != f[6])
    return IoStatus::fail(IoCode::protocol, name() + ": reply checksum " + hex(f[6]) + ", computed " +
                                                hex(checksum(f)));
  if (f[1] != addr || f[2] != 0 || f[3] != reply)
    return IoStatus::fail(IoCode::protocol, name() + ": expected reply " + hex(reply) + " from address " +
                                                std::to_string(addr) + ", got " + hex(f[3]) +
                                                " from " + std::to_string(f[1]));
  const int word = data_word(f);
  if (word >= kHundredthsPerTurn)
    return IoStatus::fail(IoCode::protocol, name() + ": angle " + std::to_string(word) + " beyond 35999");
  deg = wrap180(sign * (word / 100.0 - zero));
  return IoStatus::success();
}

IoStatus PelcoDHead::pose(TimeNs, PanTiltPose& out) {
  PanTiltPose p;
  if (auto st = query(kQueryPan, kPanReply, config_.pan_zero_deg, config_.pan_sign, p.pan_deg); !st.ok())
    return st;
  if (auto st = query(kQueryTilt, kTiltReply, config_.tilt_zero_deg, config_.tilt_sign, p.tilt_deg);
      !st.ok())
    return st;
  out = p;
  return IoStatus::success();
}

}  // namespace plc_io
