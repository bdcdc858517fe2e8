#pragma once
// Two hobby servos (pan_tilt_servo.hpp) on Linux PWM channels through sysfs:
// <chip>/export takes the channel number and makes <chip>/pwmN/, whose period and duty_cycle are
// in nanoseconds and whose enable starts the pulses. The frame is 20 ms (50 Hz). There is no
// feedback: the pose is modelled from the servo's calibrated speed. An angle beyond a servo's
// calibrated end points is refused, never written. close() disables the channels: the servos
// stop holding (on a head that sags unpowered, park it first).
#include <string>

#include "plc_io/pan_tilt_head.hpp"
#include "plc_io/pan_tilt_servo.hpp"

namespace plc_io {

struct PwmServoConfig {
  std::string chip = "/sys/class/pwm/pwmchip0";
  ServoAxis pan{0};
  ServoAxis tilt{1};
  PanTiltLimits limits;
  PanTiltPose park;                 // where open() sends the head
  double period_ns = 20'000'000.0;  // 50 Hz
  double export_timeout_ms = 1000.0;  // udev may take a moment to make pwmN/ writable
};

std::string validate(const PwmServoConfig& c);

class PwmServoHead final : public PanTiltHead {
 public:
  explicit PwmServoHead(PwmServoConfig config);
  std::string name() const override { return "pwm:" + config_.chip; }
  IoStatus open() override;  // exports, sets the period, parks and enables
  void close() override;     // disables
  IoStatus command(TimeNs now, const PanTiltCommand& c) override;
  IoStatus pose(TimeNs now, PanTiltPose& out) override;
  const PanTiltLimits& limits() const override { return limits_; }

 private:
  IoStatus export_channel(const ServoAxis& a);
  IoStatus write_duty(const ServoAxis& a, double deg);
  std::string channel_dir(const ServoAxis& a) const;

  PwmServoConfig config_;
  PanTiltLimits limits_;
  bool open_ = false;
  ServoSlew pan_, tilt_;
};

}  // namespace plc_io
