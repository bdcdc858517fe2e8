#pragma once
// A pan/tilt head speaking Pelco-D over a serial port (RS-485/RS-232, 2400-9600 baud 8N1).
// Frames are 7 bytes: FF addr cmd1 cmd2 data1 data2 checksum, the checksum the sum of bytes 2-6
// modulo 256. Used here: the extended absolute positions "set pan position" 00 4B and "set tilt
// position" 00 4D (hundredths of a degree, 0-35999, data1 high byte), the queries 00 51 / 00 53
// answered by 00 59 / 00 5B frames with the angle, and the standard move frame (pan/tilt speeds
// 0x00-0x3F in data1/data2) for jogging at a speed.
//
// Speed: Pelco-D's absolute position commands carry none; the head moves to them at its own
// positioning speed (positioning_speed_deg_s, from its datasheet, for the controller's limits).
// The aim controller paces the following by sending a position every frame; jog() moves at a
// given speed through the move frame. Every reply's checksum is verified; a head that does not
// answer within reply_timeout_ms is a fault (IoCode::timeout).
#include <array>
#include <cstdint>
#include <string>

#include "plc_io/pan_tilt_head.hpp"
#include "plc_io/serial_port.hpp"

namespace plc_io {

namespace pelco_d {

using Frame = std::array<std::uint8_t, 7>;

inline constexpr std::uint8_t kSync = 0xFF;
inline constexpr std::uint8_t kSetPan = 0x4B, kSetTilt = 0x4D;        // cmd2, extended commands
inline constexpr std::uint8_t kQueryPan = 0x51, kQueryTilt = 0x53;
inline constexpr std::uint8_t kPanReply = 0x59, kTiltReply = 0x5B;
inline constexpr std::uint8_t kRight = 0x02, kLeft = 0x04, kUp = 0x08, kDown = 0x10;  // move cmd2 bits
inline constexpr std::uint8_t kMaxSpeed = 0x3F;  // pan/tilt speed byte of the move frame
inline constexpr int kHundredthsPerTurn = 36000;

std::uint8_t checksum(const Frame& f);
Frame make(std::uint8_t address, std::uint8_t cmd1, std::uint8_t cmd2, std::uint8_t data1,
           std::uint8_t data2);
// The 16-bit value of data1:data2 (high byte first).
int data_word(const Frame& f);

}  // namespace pelco_d

struct PelcoDConfig {
  std::string device = "/dev/ttyUSB0";
  int baud = 9600;
  int address = 1;  // 1-255: the head's Pelco-D address (DIP switches)
  PanTiltLimits limits;
  // Calibration: head angle = sign x cell angle + zero, in the head's 0-359.99 degree units.
  double pan_zero_deg = 0.0, tilt_zero_deg = 0.0;
  int pan_sign = +1, tilt_sign = +1;
  double positioning_speed_deg_s = 100.0;  // how fast the head goes to an absolute position
  double jog_max_speed_deg_s = 60.0;       // the head's speed at move speed byte 0x3F
  double reply_timeout_ms = 100.0;
};

// Empty when valid; else what is wrong, naming the key.
std::string validate(const PelcoDConfig& c);

class PelcoDHead final : public PanTiltHead {
 public:
  explicit PelcoDHead(PelcoDConfig config) : config_(std::move(config)) {}
  std::string name() const override { return "pelco-d:" + config_.device; }
  IoStatus open() override;  // opens the port and asks the head where it is: it must answer
  void close() override;     // stops any jog and releases the port
  IoStatus command(TimeNs now, const PanTiltCommand& c) override;
  IoStatus pose(TimeNs now, PanTiltPose& out) override;
  const PanTiltLimits& limits() const override { return config_.limits; }

  // Moves each axis continuously at the given signed speed (deg/s of the cell's axes) until the
  // next command, jog or stop.
  IoStatus jog(double pan_deg_s, double tilt_deg_s);
  IoStatus stop();

 private:
  IoStatus send(const pelco_d::Frame& f);
  IoStatus send_position(std::uint8_t cmd2, int hundredths, int& sent);
  IoStatus query(std::uint8_t what, std::uint8_t reply, double zero, int sign, double& deg);
  int to_head(double deg, double zero, int sign) const;

  PelcoDConfig config_;
  SerialPort port_;
  int sent_pan_ = -1, sent_tilt_ = -1;  // last absolute positions sent, hundredths
};

}  // namespace plc_io
