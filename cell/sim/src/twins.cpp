#include "cell/sim/twins.hpp"

#include <cmath>

namespace cell::sim {

using plc_io::IoCode;
using plc_io::IoStatus;

SimCamera::SimCamera(Line& line, plc_io::Clock& clock, SimFaults faults)
    : line_(line), clock_(clock), faults_(faults) {}

IoStatus SimCamera::open() {
  open_ = true;
  return IoStatus::success();
}

camera::CameraInfo SimCamera::info() const {
  return {line_.config().width_px, line_.config().height_px, line_.frame_rate_hz()};
}

IoStatus SimCamera::grab(camera::Frame& out, plc_io::TimeNs timeout) {
  if (!open_) return IoStatus::fail(IoCode::not_open, "sim-camera: grab() before open()");
  const std::uint64_t seq = next_sequence_;
  const auto exposure =
      static_cast<plc_io::TimeNs>(std::llround(static_cast<double>(seq) * 1e9 / line_.frame_rate_hz()));
  if (exposure > line_.end_time()) return IoStatus::fail(IoCode::end_of_stream, "sim-camera: run complete");
  const bool silent = faults_.camera_silent_from_frame != 0 && seq >= faults_.camera_silent_from_frame &&
                      seq < faults_.camera_silent_from_frame + faults_.camera_silent_frames;
  if (silent) {
    ++next_sequence_;
    clock_.sleep_until(clock_.now() + timeout);
    return IoStatus::fail(IoCode::timeout, "sim-camera: no frame within the timeout (injected)");
  }
  clock_.sleep_until(exposure);
  line_.render(exposure, out.image);
  out.exposure = exposure;
  out.sequence = seq;
  ++next_sequence_;
  return IoStatus::success();
}

IoStatus SimBelt::read_at(plc_io::TimeNs t, plc_io::BeltSample& out) {
  if (t < 0) return IoStatus::fail(IoCode::unavailable, "sim-belt: no belt before the start");
  out.time = t;
  out.travel_mm = line_.travel_mm(t);
  out.speed_mm_s = line_.speed_mm_s(t);
  if (!std::isfinite(out.travel_mm) || !std::isfinite(out.speed_mm_s))
    return IoStatus::fail(IoCode::bad_value, "sim-belt: travel is not finite");
  return IoStatus::success();
}

IoStatus SimRejectArm::open() {
  open_ = true;
  return IoStatus::success();
}

bool SimRejectArm::jammed(std::uint64_t pulse_number) const {
  const std::uint64_t from = faults_.arm_jammed_from_pulse;
  return from != 0 && pulse_number >= from && pulse_number < from + faults_.arm_jammed_pulses;
}

IoStatus SimRejectArm::pulse(plc_io::TimeNs now, plc_io::TimeNs /*length_ns*/) {
  if (!open_) return IoStatus::fail(IoCode::not_open, "sim-reject-arm: pulse() before open()");
  // A jammed arm: the output was driven (the pulse succeeds), the arm did not move.
  if (!jammed(++pulses_)) line_.strike(now);
  return IoStatus::success();
}

IoStatus SimRejectConfirm::open() {
  open_ = true;
  seen_ = line_.strike_count();
  return IoStatus::success();
}

IoStatus SimRejectConfirm::poll(plc_io::TimeNs now, std::vector<plc_io::TimeNs>& edges) {
  if (!open_) return IoStatus::fail(IoCode::not_open, "sim-reject-confirm: poll() before open()");
  // Strikes come in time order (one arm, one latency), so the first not yet due ends the scan.
  while (const auto s = line_.strike_at(seen_)) {
    if (s->strike_time + delay_ns_ > now) break;
    edges.push_back(s->strike_time + delay_ns_);
    ++seen_;
  }
  return IoStatus::success();
}

}  // namespace cell::sim
