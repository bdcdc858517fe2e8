#include "cell/sim/twins.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "frame_pump.hpp"

namespace cell::sim {

using plc_io::IoCode;
using plc_io::IoStatus;

namespace {

bool in_window(std::uint64_t seq, std::uint64_t from, std::uint64_t count) {
  return from != 0 && seq >= from && seq < from + count;
}

}  // namespace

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

camera::CameraInfo SimCamera::info() const {
  return {line_.config().width_px, line_.config().height_px, line_.frame_rate_hz()};
}

plc_io::TimeNs SimCamera::exposure_of(std::uint64_t sequence) const {
  return static_cast<plc_io::TimeNs>(
      std::llround(static_cast<double>(sequence) * 1e9 / line_.frame_rate_hz()));
}

plc_io::TimeNs SimCamera::stall_ns() const { return plc_io::ns_from_ms(faults_.stall_ms); }

camera::CameraStats SimCamera::stats() const {
  camera::CameraStats s = stats_;
  s.connected = open_;
  return s;
}

// On the wall clock the frames come made from the pump; the injected faults act on them as they
// would on frames rendered at their exposure.
IoStatus SimCamera::grab_ahead(camera::Frame& out, plc_io::TimeNs timeout) {
  pump_->start();
  for (;;) {
    auto f = pump_->next(clock_.now() + timeout);
    if (!f) {
      if (pump_->at_end()) return IoStatus::fail(IoCode::end_of_stream, "sim-camera: run complete");
      ++stats_.grab_timeouts;
      return IoStatus::fail(IoCode::timeout, "sim-camera: no frame within the timeout (renderer behind)");
    }
    stats_.frames_missed += f->sequence - next_sequence_;  // the renderer could not make them in time
    next_sequence_ = f->sequence + 1;
    if (in_window(f->sequence, faults_.camera_drop_from_frame, faults_.camera_dropped_frames)) {
      ++stats_.frames_missed;
      continue;
    }
    const plc_io::TimeNs delivered = f->exposure + timing_.readout_ns;
    if (in_window(f->sequence, faults_.camera_silent_from_frame, faults_.camera_silent_frames)) {
      ++stats_.grab_timeouts;
      clock_.sleep_until(std::min(clock_.now() + timeout, delivered));
      return IoStatus::fail(IoCode::timeout, "sim-camera: no frame within the timeout (injected)");
    }
    clock_.sleep_until(f->sequence == faults_.stall_at_frame ? delivered + stall_ns() : delivered);
    if (in_window(f->sequence, faults_.camera_corrupt_from_frame, faults_.camera_corrupt_frames)) {
      ++stats_.frames_corrupt;
      return IoStatus::fail(camera::kCorruptFrame,
                            "sim-camera: frame " + std::to_string(f->sequence) + " incomplete (injected): dropped");
    }
    out.image = std::move(f->image);
    out.exposure = f->exposure;
    out.sequence = f->sequence;
    ++stats_.frames_delivered;
    return IoStatus::success();
  }
}

IoStatus SimCamera::grab(camera::Frame& out, plc_io::TimeNs timeout) {
  if (!open_) return IoStatus::fail(IoCode::not_open, "sim-camera: grab() before open()");
  if (pump_) return grab_ahead(out, timeout);
  // Dropped frames are skipped as if they had never been sent: only the gap shows.
  while (in_window(next_sequence_, faults_.camera_drop_from_frame, faults_.camera_dropped_frames)) {
    ++next_sequence_;
    ++stats_.frames_missed;
  }
  const std::uint64_t seq = next_sequence_;
  const plc_io::TimeNs exposure = exposure_of(seq);
  if (exposure > line_.end_time()) return IoStatus::fail(IoCode::end_of_stream, "sim-camera: run complete");
  // A frame due after the grab's deadline is not waited for: it is still to come.
  if (exposure > clock_.now() + timeout) {
    clock_.sleep_until(clock_.now() + timeout);
    ++stats_.grab_timeouts;
    return IoStatus::fail(IoCode::timeout, "sim-camera: no frame within the timeout");
  }
  if (in_window(seq, faults_.camera_silent_from_frame, faults_.camera_silent_frames)) {
    ++next_sequence_;
    ++stats_.grab_timeouts;
    clock_.sleep_until(clock_.now() + timeout);
    return IoStatus::fail(IoCode::timeout, "sim-camera: no frame within the timeout (injected)");
  }
  ++next_sequence_;
  clock_.sleep_until(seq == faults_.stall_at_frame ? exposure + stall_ns() : exposure);
  if (in_window(seq, faults_.camera_corrupt_from_frame, faults_.camera_corrupt_frames)) {
    ++stats_.frames_corrupt;
    return IoStatus::fail(camera::kCorruptFrame,
                          "sim-camera: frame " + std::to_string(seq) + " incomplete (injected): dropped");
  }
  if (head_ != nullptr) {
    line_.render_view(exposure, head_->image_from_belt(exposure), out.image);
  } else if (in_window(seq, faults_.blind_from_frame, faults_.blind_frames)) {
    line_.render(exposure, out.image, ViewBandMm{faults_.blind_from_x_mm, faults_.blind_to_x_mm});
  } else {
    line_.render(exposure, out.image);
  }
  out.exposure = exposure;
  out.sequence = seq;
  ++stats_.frames_delivered;
  return IoStatus::success();
}

IoStatus SimBelt::read_at(plc_io::TimeNs t, plc_io::BeltSample& out) {
  if (t < 0) return IoStatus::fail(IoCode::unavailable, "sim-belt: no belt before the start");
  const double t_s = plc_io::s_from_ns(t);
  if (faults_.belt_fail_from_s >= 0 && t_s >= faults_.belt_fail_from_s && t_s < faults_.belt_fail_from_s + faults_.belt_fail_for_s)
    return IoStatus::fail(IoCode::unavailable, "sim-belt: encoder link down (injected)");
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
  return in_fault_window(pulse_number, faults_.arm_jammed_from_pulse, faults_.arm_jammed_pulses);
}

IoStatus SimRejectArm::pulse(plc_io::TimeNs now, plc_io::TimeNs /*length_ns*/) {
  if (!open_) return IoStatus::fail(IoCode::not_open, "sim-reject-arm: pulse() before open()");
  if (in_fault_window(++pulses_, faults_.output_down_from_pulse, faults_.output_down_pulses))
    return IoStatus::fail(IoCode::unavailable, "sim-reject-arm: output link down (injected)");
  // A jammed arm: the output was driven (the pulse succeeds), the arm did not move.
  if (!jammed(pulses_)) line_.strike(now);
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
    ++seen_;  // strike number seen_, 1-based
    if (!in_fault_window(seen_, faults_.confirm_lost_from_strike, faults_.confirm_lost_strikes))
      edges.push_back(s->strike_time + delay_ns_);
  }
  return IoStatus::success();
}

IoStatus SimPartSensor::open() {
  open_ = true;
  edge_travel_mm_.clear();
  for (const TruthPart& p : line_.truth()) edge_travel_mm_.push_back(x_mm_ - p.leading_edge_u_mm());
  std::sort(edge_travel_mm_.begin(), edge_travel_mm_.end());
  // A part already past the sensor when it opens made its edge before anyone listened.
  const double now_mm = line_.travel_mm(0);
  seen_ = static_cast<std::size_t>(std::upper_bound(edge_travel_mm_.begin(), edge_travel_mm_.end(), now_mm) -
                                   edge_travel_mm_.begin());
  return IoStatus::success();
}

IoStatus SimPartSensor::poll(plc_io::TimeNs now, std::vector<plc_io::TimeNs>& edges) {
  if (!open_) return IoStatus::fail(IoCode::not_open, "sim-part-sensor: poll() before open()");
  const double now_mm = line_.travel_mm(now);
  for (; seen_ < edge_travel_mm_.size() && edge_travel_mm_[seen_] <= now_mm; ++seen_)
    edges.push_back(std::min(now, line_.time_at_travel(edge_travel_mm_[seen_])));
  return IoStatus::success();
}

}  // namespace cell::sim
