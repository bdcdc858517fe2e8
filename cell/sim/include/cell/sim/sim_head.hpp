#pragma once
// The simulator's pan/tilt head: the same PanTiltHead interface the real drivers implement. A
// command takes effect after a lag; each axis then moves towards its target at most at the
// commanded speed (and the head's), accelerating and braking within its acceleration limit. Its
// geometry (calibration::HeadGeometry) places the camera, so the simulated camera renders the
// view from the pose the head is really at when a frame is exposed.
#include <deque>
#include <mutex>
#include <string>

#include <opencv2/core.hpp>

#include "calibration/head_geometry.hpp"
#include "plc_io/pan_tilt_head.hpp"

namespace cell::sim {

struct SimHeadConfig {
  plc_io::PanTiltLimits limits;
  double lag_ms = 20.0;  // command to motion
  plc_io::PanTiltPose start;
  // Fault injection (STYLE 6): from silent_from_s for silent_for_s the head stops answering
  // (pose() and command() time out) and holds still.
  double silent_from_s = -1.0;  // < 0: never
  double silent_for_s = 0.0;
};

class SimPanTiltHead final : public plc_io::PanTiltHead {
 public:
  SimPanTiltHead(SimHeadConfig config, const calibration::HeadGeometry& geometry);
  std::string name() const override { return "sim-pan-tilt"; }
  plc_io::IoStatus open() override;
  void close() override { open_ = false; }
  plc_io::IoStatus command(plc_io::TimeNs now, const plc_io::PanTiltCommand& c) override;
  plc_io::IoStatus pose(plc_io::TimeNs now, plc_io::PanTiltPose& out) override;
  const plc_io::PanTiltLimits& limits() const override { return config_.limits; }

  // Where the head really is at t (no fault, no query): what the camera sees from.
  plc_io::PanTiltPose true_pose(plc_io::TimeNs t);
  // Belt mm -> image px for the camera on the head at t.
  cv::Matx33d image_from_belt(plc_io::TimeNs t);

 private:
  struct Axis {
    double pos = 0.0, vel = 0.0, target = 0.0, speed = 0.0;
  };
  bool silent(plc_io::TimeNs t) const;
  void advance(plc_io::TimeNs t);
  void step(Axis& a, double dt) const;

  SimHeadConfig config_;
  calibration::HeadModel model_;
  std::mutex mutex_;  // the camera (acquisition) reads while the loop commands
  bool open_ = false;
  plc_io::TimeNs now_ = 0;
  Axis pan_, tilt_;
  std::deque<std::pair<plc_io::TimeNs, plc_io::PanTiltCommand>> pending_;
};

}  // namespace cell::sim
