// The pan/tilt head drivers against real peers: Pelco-D and Maestro over a pseudo-terminal pair
// (test_pan_tilt_peers.hpp), Linux PWM against a sysfs tree this test makes in a temp dir.
#include <doctest/doctest.h>

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include "plc_io/pan_tilt_maestro.hpp"
#include "plc_io/pan_tilt_pelco_d.hpp"
#include "plc_io/pan_tilt_pwm.hpp"
#include "test_pan_tilt_peers.hpp"

using namespace plc_io;
using pan_tilt_test::MaestroPeer;
using pan_tilt_test::PelcoPeer;
using pan_tilt_test::PtyPair;

namespace {

// The head's units as the Pelco-D spec states them: hundredths of a degree, 0-35999.
int hundredths(double head_deg) {
  const long h = std::lround(head_deg * 100.0);
  return static_cast<int>(((h % 36000) + 36000) % 36000);
}

double cell_angle(double head_deg, double zero, int sign) {
  double d = sign * (head_deg - zero);
  while (d > 180) d -= 360;
  while (d <= -180) d += 360;
  return d;
}

PelcoDConfig pelco_config(const PtyPair& pty) {
  PelcoDConfig c;
  c.device = pty.slave_path();
  c.address = 3;
  c.pan_zero_deg = 10.0;  // the head's 10.00 deg is the cell's pan 0
  c.tilt_sign = -1;       // and its tilt runs the other way
  c.positioning_speed_deg_s = 100.0;
  c.limits.max_speed_deg_s = 100.0;
  c.reply_timeout_ms = 50.0;
  return c;
}

}  // namespace

TEST_CASE("Pelco-D frames carry the sum of bytes 2-6 as their checksum") {
  // Set pan position to 80.00 deg (8000 = 0x1F40) at address 1: 01+00+4B+1F+40 = AB.
  const auto f = pelco_d::make(1, 0x00, pelco_d::kSetPan, 0x1F, 0x40);
  CHECK(f == pelco_d::Frame{0xFF, 0x01, 0x00, 0x4B, 0x1F, 0x40, 0xAB});
  CHECK(pelco_d::make(1, 0, pelco_d::kQueryPan, 0, 0) == pelco_d::Frame{0xFF, 0x01, 0x00, 0x51, 0x00, 0x00, 0x52});
  CHECK(pelco_d::data_word(f) == 8000);
  PelcoDConfig bad;
  bad.address = 0;
  CHECK(validate(bad).find("address") == 0);
}

TEST_CASE("the Pelco-D driver's trajectory is what the peer saw, and its poses are the peer's") {
  PtyPair pty;
  REQUIRE(pty.ok());
  PelcoPeer peer(pty.master(), 3, 100.0, 60.0);
  const PelcoDConfig c = pelco_config(pty);
  PelcoDHead head(c);
  const auto opened = head.open();
  REQUIRE_MESSAGE(opened.ok(), opened.message);
  std::vector<PelcoPeer::Received> expected;
  int last_pan = -1, last_tilt = -1;
  bool saw_motion = false;
  for (int k = 0; k < 30; ++k) {
    const double t = 0.1 * k;
    peer.now_s = t;
    const PanTiltPose target{20.0 * std::sin(0.2 * k), 8.0 * std::cos(0.3 * k)};
    REQUIRE(head.command(ns_from_s(t), {target, 0, 0}).ok());
    const int pan = hundredths(target.pan_deg + 10.0), tilt = hundredths(-target.tilt_deg);
    if (pan != last_pan) expected.push_back({0x4B, pan});
    if (tilt != last_tilt) expected.push_back({0x4D, tilt});
    last_pan = pan, last_tilt = tilt;
    PanTiltPose at_t;
    REQUIRE(head.pose(ns_from_s(t), at_t).ok());  // answered: the peer has read the targets at t
    peer.now_s = t + 0.05;  // half a step later the head is on its way at 100 deg/s
    PanTiltPose p;
    const auto st = head.pose(ns_from_s(t + 0.05), p);
    REQUIRE_MESSAGE(st.ok(), st.message);
    CHECK(p.pan_deg == doctest::Approx(cell_angle(peer.pan_at(t + 0.05), 10.0, 1)).epsilon(1e-4));
    CHECK(p.tilt_deg == doctest::Approx(cell_angle(peer.tilt_at(t + 0.05), 0.0, -1)).epsilon(1e-4));
    if (std::abs(p.pan_deg - target.pan_deg) > 0.5) saw_motion = true;
  }
  CHECK(saw_motion);  // finite speed: some targets were not yet reached
  const auto got = peer.received();
  REQUIRE(got.size() == expected.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    CHECK_MESSAGE(got[i].cmd2 == expected[i].cmd2, "frame " << i);
    CHECK_MESSAGE(got[i].word == expected[i].word, "frame " << i);
  }
  CHECK(peer.bad_checksums() == 0);
  // Every frame arrived whole: positions, plus two queries per pose read (and the one at open).
  CHECK(peer.frames() == static_cast<int>(expected.size()) + 2 * 61);

  // Outside the limits: refused, nothing sent.
  const int before = peer.frames();
  CHECK(head.command(0, {{60.0, 0.0}, 0, 0}).code == IoCode::config);
  CHECK(peer.frames() == before);
  head.close();
}

TEST_CASE("the Pelco-D driver jogs at a speed through the move frame, and stops") {
  PtyPair pty;
  REQUIRE(pty.ok());
  PelcoPeer peer(pty.master(), 3, 100.0, 60.0);
  PelcoDHead head(pelco_config(pty));
  REQUIRE(head.open().ok());
  peer.now_s = 1.0;
  REQUIRE(head.jog(30.0, -15.0).ok());  // tilt runs reversed on this head: up at 15 deg/s
  PanTiltPose p;
  REQUIRE(head.pose(0, p).ok());  // answered: the peer has read the jog at 1.0
  peer.now_s = 1.5;
  REQUIRE(head.pose(0, p).ok());
  // Speed bytes 32/63 and 16/63 of 60 deg/s for half a second.
  CHECK(p.pan_deg == doctest::Approx(-10.0 + 0.5 * 60.0 * 32 / 63).epsilon(1e-3));  // from the head's 0
  CHECK(p.tilt_deg == doctest::Approx(-(0.5 * 60.0 * 16 / 63)).epsilon(1e-3));
  REQUIRE(head.stop().ok());
  REQUIRE(head.pose(0, p).ok());  // answered after the stop frame: the peer has read it
  const auto got = peer.received();
  REQUIRE(got.size() == 2);
  CHECK(got[0].cmd2 == (pelco_d::kRight | pelco_d::kUp));
  CHECK(got[0].word == (32 << 8 | 16));
  CHECK(got[1].cmd2 == 0);
  CHECK(got[1].word == 0);
}

TEST_CASE("a Pelco-D reply with a wrong checksum is a protocol fault; silence is a timeout") {
  PtyPair pty;
  REQUIRE(pty.ok());
  PelcoPeer peer(pty.master(), 3, 100.0, 60.0);
  PelcoDHead head(pelco_config(pty));
  REQUIRE(head.open().ok());
  peer.corrupt_replies = true;
  PanTiltPose p{1.0, 2.0};
  const auto bad = head.pose(0, p);
  CHECK(bad.code == IoCode::protocol);
  CHECK(bad.message.find("checksum") != std::string::npos);
  CHECK(p.pan_deg == 1.0);  // left as it was
  peer.corrupt_replies = false;
  CHECK(head.pose(0, p).ok());
  peer.mute = true;
  const auto t0 = std::chrono::steady_clock::now();
  const auto silent = head.pose(0, p);
  CHECK(silent.code == IoCode::timeout);
  CHECK(std::chrono::steady_clock::now() - t0 < std::chrono::seconds(5));  // bounded, not hung
  head.close();
  PelcoDHead second(pelco_config(pty));
  CHECK(second.open().code == IoCode::timeout);  // a head that never answers does not open
}

namespace {

MaestroConfig maestro_config(const PtyPair& pty) {
  MaestroConfig c;
  c.device = pty.slave_path();
  // This pan servo's usable travel: 600-2300 us for -80..+85 deg; the tilt servo is mounted the
  // other way round: 700 us is +60 deg, 2200 us is -60 deg.
  c.pan = {0, 600.0, 2300.0, -80.0, 85.0, 500.0};
  c.tilt = {1, 700.0, 2200.0, 60.0, -60.0, 400.0};
  c.limits.pan_min_deg = -90, c.limits.pan_max_deg = 90;
  c.limits.tilt_min_deg = -45, c.limits.tilt_max_deg = 45;
  c.limits.max_accel_deg_s2 = 3000;
  c.reply_timeout_ms = 50.0;
  return c;
}

// The pulse for an angle from the servo's two calibrated points, as a straight line.
double pulse_us(double deg, double us0, double deg0, double us1, double deg1) {
  return us0 + (deg - deg0) * (us1 - us0) / (deg1 - deg0);
}

}  // namespace

TEST_CASE("the Maestro driver's targets stay within each servo's end points, as the peer decodes them") {
  PtyPair pty;
  REQUIRE(pty.ok());
  MaestroPeer peer(pty.master());
  peer.set_end_points(0, 600 * 4, 2300 * 4);
  peer.set_end_points(1, 700 * 4, 2200 * 4);
  MaestroHead head(maestro_config(pty));
  // The limits narrow to what the servos reach: pan -80..85, tilt -45..45 (config) within -60..60.
  CHECK(head.limits().pan_min_deg == -80.0);
  CHECK(head.limits().pan_max_deg == 85.0);
  CHECK(head.limits().max_speed_deg_s == 400.0);
  const auto opened = head.open();
  REQUIRE_MESSAGE(opened.ok(), opened.message);
  // Acceleration: 3000 deg/s^2 x (1700 / 165) us/deg x 0.0032.
  CHECK(peer.channel(0).accel == static_cast<int>(std::lround(3000 * 1700.0 / 165.0 * 0.0032)));
  std::vector<MaestroPeer::Target> expected{
      {0, static_cast<int>(std::lround(4 * pulse_us(0, 600, -80, 2300, 85)))},
      {1, static_cast<int>(std::lround(4 * pulse_us(0, 700, 60, 2200, -60)))}};  // the park pose
  for (int k = 0; k < 20; ++k) {
    const double t = 0.05 * k;
    peer.now_s = t;
    const PanTiltPose target{70.0 * std::sin(0.4 * k), 40.0 * std::cos(0.5 * k)};
    REQUIRE(head.command(ns_from_s(t), {target, 120.0, 0.0}).ok());
    expected.push_back({0, static_cast<int>(std::lround(4 * pulse_us(target.pan_deg, 600, -80, 2300, 85)))});
    expected.push_back({1, static_cast<int>(std::lround(4 * pulse_us(target.tilt_deg, 700, 60, 2200, -60)))});
    peer.now_s = t + 0.02;
    PanTiltPose p;
    const auto st = head.pose(0, p);
    REQUIRE_MESSAGE(st.ok(), st.message);
    const double pan_us = std::round(peer.position_q(0, t + 0.02)) / 4.0;
    CHECK(p.pan_deg == doctest::Approx(-80.0 + (pan_us - 600.0) * 165.0 / 1700.0).epsilon(1e-6));
  }
  // 120 deg/s on the pan servo: (0.25 us)/(10 ms) units of 120 x 1700 / 165 x 0.04; tilt at the
  // head's limit (its servo's 400 deg/s).
  CHECK(peer.channel(0).speed == static_cast<int>(std::lround(120.0 * 1700.0 / 165.0 * 0.04)));
  CHECK(peer.channel(1).speed == static_cast<int>(std::lround(400.0 * 1500.0 / 120.0 * 0.04)));
  const auto got = peer.targets();
  REQUIRE(got.size() == expected.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    CHECK_MESSAGE(got[i].channel == expected[i].channel, "target " << i);
    CHECK_MESSAGE(got[i].quarter_us == expected[i].quarter_us, "target " << i);
  }
  CHECK(peer.outside_end_points() == 0);
  CHECK(peer.malformed() == 0);

  // Beyond the pan servo's calibration (and so its limits): refused before anything is sent.
  CHECK(head.command(0, {{86.0, 0.0}, 0, 0}).code == IoCode::config);
  CHECK(peer.targets().size() == expected.size());
  peer.mute = true;
  PanTiltPose p;
  CHECK(head.pose(0, p).code == IoCode::timeout);
}

TEST_CASE("Maestro configuration errors name the key") {
  MaestroConfig c;
  c.pan.min_us = 400;
  CHECK(validate(c).find("pan.min_us") == 0);
  c = MaestroConfig{};
  c.tilt.channel = 0;
  CHECK(validate(c).find("pan.channel/tilt.channel") == 0);
  c = MaestroConfig{};
  c.park = {200.0, 0.0};
  CHECK(validate(c).find("park") == 0);
}

namespace {

namespace fs = std::filesystem;

std::string read_file(const fs::path& p) {
  std::ifstream in(p);
  std::string s;
  std::getline(in, s);
  return s;
}

// A pwmchip as the kernel shows it: `export` takes a channel number and the channel's directory
// appears with period, duty_cycle and enable (here a thread of the test plays the kernel).
class FakePwmChip {
 public:
  explicit FakePwmChip(bool answers) : dir_(fs::temp_directory_path() / ("cell_pwm_" + std::to_string(::getpid()))) {
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    std::ofstream(dir_ / "export") << "";
    std::ofstream(dir_ / "npwm") << "4\n";
    if (answers) kernel_ = std::thread([this] { run(); });
  }
  ~FakePwmChip() {
    stop_ = true;
    if (kernel_.joinable()) kernel_.join();
    fs::remove_all(dir_);
  }
  const fs::path& dir() const { return dir_; }
  int exports() const { return exports_; }

 private:
  void run() {
    while (!stop_) {
      const std::string ch = read_file(dir_ / "export");
      if (!ch.empty()) {
        const fs::path d = dir_ / ("pwm" + ch);
        fs::create_directories(d);
        for (const char* f : {"period", "duty_cycle", "enable"}) std::ofstream(d / f) << "0\n";
        std::ofstream(dir_ / "export", std::ios::trunc) << "";
        ++exports_;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  }
  fs::path dir_;
  std::atomic<bool> stop_{false};
  std::atomic<int> exports_{0};
  std::thread kernel_;
};

PwmServoConfig pwm_config(const FakePwmChip& chip) {
  PwmServoConfig c;
  c.chip = chip.dir().string();
  c.pan = {0, 550.0, 2350.0, -90.0, 90.0, 500.0};
  c.tilt = {2, 1000.0, 2000.0, -45.0, 45.0, 500.0};
  c.park = {10.0, -5.0};
  c.export_timeout_ms = 500.0;
  return c;
}

}  // namespace

TEST_CASE("the PWM driver exports, writes period and duty cycle in ns, and refuses angles beyond calibration") {
  FakePwmChip chip(true);
  PwmServoHead head(pwm_config(chip));
  const auto opened = head.open();
  REQUIRE_MESSAGE(opened.ok(), opened.message);
  CHECK(chip.exports() == 2);
  const fs::path pan = chip.dir() / "pwm0", tilt = chip.dir() / "pwm2";
  CHECK(read_file(pan / "period") == "20000000");
  CHECK(read_file(pan / "enable") == "1");
  // Park: pan 10 deg = 550 + 100 x 1800 / 180 = 1550 us; tilt -5 deg = 1000 + 40 x 1000 / 90 us.
  CHECK(read_file(pan / "duty_cycle") == "1550000");
  CHECK(read_file(tilt / "duty_cycle") == std::to_string(std::llround((1000.0 + 40.0 * 1000.0 / 90.0) * 1000.0)));

  REQUIRE(head.command(ns_from_s(1.0), {{-30.0, 20.0}, 0, 0}).ok());
  CHECK(read_file(pan / "duty_cycle") == "1150000");
  CHECK(read_file(tilt / "duty_cycle") == std::to_string(std::llround((1000.0 + 65.0 * 1000.0 / 90.0) * 1000.0)));
  // No feedback: the pose is modelled at the servo's 500 deg/s. 40 ms in: 20 deg of 40 moved.
  PanTiltPose p;
  REQUIRE(head.pose(ns_from_s(1.04), p).ok());
  CHECK(p.pan_deg == doctest::Approx(-10.0));
  CHECK(p.tilt_deg == doctest::Approx(15.0));
  REQUIRE(head.pose(ns_from_s(2.0), p).ok());
  CHECK(p.pan_deg == doctest::Approx(-30.0));

  // Beyond the tilt servo's calibrated end points: refused, nothing written.
  CHECK(head.command(ns_from_s(2.0), {{0.0, 46.0}, 0, 0}).code == IoCode::config);
  CHECK(read_file(pan / "duty_cycle") == "1150000");
  head.close();
  CHECK(read_file(pan / "enable") == "0");
  CHECK(read_file(tilt / "enable") == "0");
}

TEST_CASE("a PWM channel that never appears after export is reported, in bounded time") {
  FakePwmChip chip(false);  // no kernel behind it
  PwmServoConfig c = pwm_config(chip);
  c.export_timeout_ms = 50.0;
  PwmServoHead head(c);
  const auto st = head.open();
  CHECK(st.code == IoCode::unavailable);
  CHECK(st.message.find("pwm0") != std::string::npos);
  CHECK(read_file(chip.dir() / "export") == "0");  // it asked for the channel
}
