#include "recording_camera.hpp"

#include <optional>

#include "plc_io/log.hpp"

namespace cell::app {

RecordingCamera::RecordingCamera(std::unique_ptr<camera::Camera> inner, plc_io::BeltPosition& belt,
                                 camera::FrameRecorderConfig config)
    : inner_(std::move(inner)), belt_(belt), recorder_(std::move(config)) {}

RecordingCamera::~RecordingCamera() { close(); }

void RecordingCamera::close() {
  inner_->close();
  recorder_.close();
  const camera::RecorderCounts n = recorder_.counts();
  if (n.frames_dropped + n.write_errors > 0)
    plc_io::logger("record")->warn("{}: {} frames recorded, {} dropped (writer behind), {} not written", recorder_.folder(),
                                   n.frames_written, n.frames_dropped, n.write_errors);
}

plc_io::IoStatus RecordingCamera::grab(camera::Frame& out, plc_io::TimeNs timeout) {
  const plc_io::IoStatus st = inner_->grab(out, timeout);
  if (!st.ok()) return st;
  // The travel at the exposure, as the loop places the frame: a replay answers the same.
  plc_io::BeltSample at{};
  std::optional<double> travel;
  if (belt_.read_at(out.exposure, at).ok()) travel = at.travel_mm;
  recorder_.submit(out, travel);
  return st;
}

}  // namespace cell::app
