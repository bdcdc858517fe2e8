#include "cell/sim/twins.hpp"

#include <algorithm>
#include <cmath>

#include "frame_pump.hpp"

namespace cell::sim {

using plc_io::IoCode;
using plc_io::IoStatus;

SimCamera::SimCamera(Line& line, plc_io::Clock& clock, SimFaults faults, SimCameraTiming timing,
                     SimPanTiltHead* head)
    : line_(line), clock_(clock), faults_(faults), timing_(timing), head_(head) {}

SimCamera::~SimCamera() = default;

IoStatus SimCamera::open() {
  if (timing_.render_ahead && !pump_) {
    const auto period = plc_io::ns_from_s(1.0 / line_.frame_rate_hz());
    pump_ = std::make_unique<detail::FramePump>(line_, clock_, timing_.frames_ahead, period);
  }
  open_ = true;
  return IoStatus::success();
}

void SimCamera::close() {
  pump_.reset();
  open_ = false;
}

std::uint64_t SimCamera::frames_dropped() const { return pump_ ? pump_->dropped() : 0; }

bool SimCamera::silent(std::uint64_t seq) const {
  return faults_.camera_silent_from_frame != 0 && seq >= faults_.camera_silent_from_frame &&
         seq < faults_.camera_silent_from_frame + faults_.camera_silent_frames;
}

IoStatus SimCamera::grab_ahead(camera::Frame& out, plc_io::TimeNs timeout) {
  pump_->start();
  auto f = pump_->next(clock_.now() + timeout);
  if (!f) {
    if (pump_->at_end()) return IoStatus::fail(IoCode::end_of_stream, "sim-camera: run complete");
    return IoStatus::fail(IoCode::timeout, "sim-camera: no frame within the timeout (renderer behind)");
  }
  const plc_io::TimeNs delivered = f->exposure + timing_.readout_ns;
  if (silent(f->sequence)) {
    clock_.sleep_until(std::min(clock_.now() + timeout, delivered));
    return IoStatus::fail(IoCode::timeout, "sim-camera: no frame within the timeout (injected)");
  }
  clock_.sleep_until(delivered);
  out.image = std::move(f->image);
  out.exposure = f->exposure;
  out.sequence = f->sequence;
  next_sequence_ = f->sequence + 1;
  return IoStatus::success();
}

camera::CameraInfo SimCamera::info() const {
  return {line_.config().width_px, line_.config().height_px, line_.frame_rate_hz()};
}

IoStatus SimCamera::grab(camera::Frame& out, plc_io::TimeNs timeout) {
  if (!open_) return IoStatus::fail(IoCode::not_open, "sim-camera: grab() before open()");
  if (pump_) return grab_ahead(out, timeout);
  const std::uint64_t seq = next_sequence_;
  const auto exposure =
      static_cast<plc_io::TimeNs>(std::llround(static_cast<double>(seq) * 1e9 / line_.frame_rate_hz()));
  if (exposure > line_.end_time()) return IoStatus::fail(IoCode::end_of_stream, "sim-camera: run complete");
  if (silent(seq)) {
    ++next_sequence_;
    clock_.sleep_until(clock_.now() + timeout);
    return IoStatus::fail(IoCode::timeout, "sim-camera: no frame within the timeout (injected)");
  }
  clock_.sleep_until(exposure);
  if (head_ != nullptr) {
    line_.render_view(exposure, head_->image_from_belt(exposure), out.image);
  } else {
    line_.render(exposure, out.image);
  }
  out.exposure = exposure;
  out.sequence = seq;
  ++next_sequence_;
  return IoStatus::success();
}

IoStatus SimBelt::read(plc_io::TimeNs now, plc_io::BeltSample& out) {
  out.time = now;
  out.travel_mm = line_.travel_mm(now);
  out.speed_mm_s = line_.speed_mm_s(now);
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
