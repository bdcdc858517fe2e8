#pragma once
// Two hobby servos (pan_tilt_servo.hpp) through a Pololu Maestro-style USB/serial servo
// controller, in its compact protocol: set target 0x84 ch lo7 hi7 (quarter microseconds), set
// speed 0x87 ch lo7 hi7 ((0.25 us)/(10 ms); 0 = unlimited), set acceleration 0x89 ch lo7 hi7
// ((0.25 us)/(10 ms)/(80 ms), 0-255; 0 = unlimited), get position 0x90 ch, answered by two bytes,
// low first (quarter microseconds). The controller ramps each channel itself within the speed
// and acceleration given, and reports the pulse it is sending: the servo follows it with its own
// lag. A controller that does not answer within reply_timeout_ms is a fault.
#include <array>
#include <cstdint>
#include <string>

#include "plc_io/pan_tilt_head.hpp"
#include "plc_io/pan_tilt_servo.hpp"
#include "plc_io/serial_port.hpp"

namespace plc_io {

namespace maestro {

inline constexpr std::uint8_t kSetTarget = 0x84, kSetSpeed = 0x87, kSetAcceleration = 0x89;
inline constexpr std::uint8_t kGetPosition = 0x90, kGetErrors = 0xA1;
inline constexpr int kMaxAcceleration = 255;
inline constexpr int kMaxValue = 0x3FFF;  // 14 bits in two 7-bit data bytes

std::array<std::uint8_t, 4> command(std::uint8_t op, int channel, int value);
// Speed and acceleration in the controller's units from degrees through a servo's calibration.
int speed_units(const ServoAxis& a, double deg_s);
int acceleration_units(const ServoAxis& a, double deg_s2);

}  // namespace maestro

struct MaestroConfig {
  std::string device = "/dev/ttyACM0";  // the Maestro's command port
  int baud = 115200;                    // the Maestro detects the rate (USB: any)
  ServoAxis pan{0};
  ServoAxis tilt{1};
  PanTiltLimits limits;                 // narrowed to the servos' end points
  PanTiltPose park;                     // where open() sends the head (servos need a pulse to hold)
  double reply_timeout_ms = 50.0;
};

std::string validate(const MaestroConfig& c);

class MaestroHead final : public PanTiltHead {
 public:
  explicit MaestroHead(MaestroConfig config);
  std::string name() const override { return "maestro:" + config_.device; }
  IoStatus open() override;  // sets each channel's acceleration, parks, asks where it is
  void close() override { port_.close(); }
  IoStatus command(TimeNs now, const PanTiltCommand& c) override;
  IoStatus pose(TimeNs now, PanTiltPose& out) override;
  const PanTiltLimits& limits() const override { return limits_; }

 private:
  IoStatus send(const std::array<std::uint8_t, 4>& bytes);
  IoStatus set_axis(const ServoAxis& a, double deg, double speed_deg_s, int& sent_speed);
  IoStatus position(const ServoAxis& a, double& deg);

  MaestroConfig config_;
  PanTiltLimits limits_;
  SerialPort port_;
  int sent_pan_speed_ = -1, sent_tilt_speed_ = -1;
};

}  // namespace plc_io
