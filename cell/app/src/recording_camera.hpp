#pragma once
// `cell run --record DIR`: every frame the camera delivers is handed on unchanged and also to a
// FrameRecorder (lossless, off the frame thread), with the belt's travel at the frame's exposure,
// so that the folder replays through camera kind file with its own clock and belt (encoder kind
// recorded) and gives the same verdicts as the live run.
#include <memory>

#include "cell/camera/camera.hpp"
#include "cell/camera/frame_recorder.hpp"
#include "plc_io/belt_position.hpp"

namespace cell::app {

class RecordingCamera final : public camera::Camera {
 public:
  RecordingCamera(std::unique_ptr<camera::Camera> inner, plc_io::BeltPosition& belt, camera::FrameRecorderConfig config);
  ~RecordingCamera() override;

  std::string name() const override { return inner_->name(); }
  plc_io::IoStatus open() override { return inner_->open(); }
  void close() override;
  camera::CameraInfo info() const override { return inner_->info(); }
  plc_io::IoStatus grab(camera::Frame& out, plc_io::TimeNs timeout) override;
  bool at_end() const override { return inner_->at_end(); }
  camera::CameraStats stats() const override { return inner_->stats(); }
  plc_io::IoStatus software_trigger() override { return inner_->software_trigger(); }

  camera::RecorderCounts counts() const { return recorder_.counts(); }

 private:
  std::unique_ptr<camera::Camera> inner_;
  plc_io::BeltPosition& belt_;
  camera::FrameRecorder recorder_;
};

}  // namespace cell::app
