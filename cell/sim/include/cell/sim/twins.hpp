#pragma once
// The simulated line's devices: the same interfaces a real line's camera, encoder and reject
// output implement, looking at (or acting on) the simulated world.
#include <memory>
#include <string>

#include "cell/camera/camera.hpp"
#include "cell/sim/line.hpp"
#include "cell/sim/sim_head.hpp"
#include "plc_io/belt_position.hpp"
#include "plc_io/confirm_input.hpp"
#include "plc_io/reject_output.hpp"

namespace cell::sim {

// Fault injection, named in one place (STYLE 6): the twins misbehave on purpose when told.
struct SimFaults {
  // Camera faults, each over frames [from, from + count) by sequence number; from 0 = never.
  std::uint64_t camera_silent_from_frame = 0;  // grab() times out (waiting its whole timeout)
  std::uint64_t camera_silent_frames = 0;      // how many frames the camera stays silent
  // Dropped frames never arrive: the next grab() gives the frame after them (a sequence gap).
  std::uint64_t camera_drop_from_frame = 0;
  std::uint64_t camera_dropped_frames = 0;
  // Corrupt frames arrive incomplete: grab() returns camera::kCorruptFrame at their exposure.
  std::uint64_t camera_corrupt_from_frame = 0;
  std::uint64_t camera_corrupt_frames = 0;
  // The arm jams: from its pulse number `arm_jammed_from_pulse` (1-based; 0 = never) for
  // `arm_jammed_pulses` pulses the output is driven but the arm does not move, so nothing is
  // struck and the confirmation sensor sees nothing.
  std::uint64_t arm_jammed_from_pulse = 0;
  std::uint64_t arm_jammed_pulses = 0;
  // The reject output's link is down: pulses [from, from + count) (1-based; 0 = never) are refused
  // (IoCode::unavailable, as a remote coil that cannot be reached) and the arm does not move.
  std::uint64_t output_down_from_pulse = 0;
  std::uint64_t output_down_pulses = 0;
  // The confirmation sensor is blind: strikes [from, from + count) (1-based; 0 = never) happen but
  // are never reported.
  std::uint64_t confirm_lost_from_strike = 0;
  std::uint64_t confirm_lost_strikes = 0;
  // Belt reads for instants in [from, from + for) seconds of the line's time fail (IoCode::unavailable,
  // as an encoder whose link is down); from < 0 = never.
  double belt_fail_from_s = -1.0;
  double belt_fail_for_s = 0.0;
  // The simulated pan/tilt head stops answering (pose and command time out) for [from, from + for)
  // seconds of the line's time; from < 0 = never.
  double head_silent_from_s = -1.0;
  double head_silent_for_s = 0.0;
  // The frame thread stalls (a host that descheduled it: a page-fault storm, swapping): the grab
  // of frame `stall_at_frame` (0 = never) returns `stall_ms` after that frame's exposure, whatever
  // its timeout. The frames exposed meanwhile wait in the camera's buffers and come next, late.
  std::uint64_t stall_at_frame = 0;
  double stall_ms = 0.0;
  // A blind band: in frames [from, from + count) (0 = never) the camera does not see the parts
  // that lie, any of them, between x = blind_from_x_mm and blind_to_x_mm of the view (belt frame:
  // mm downstream of the optical axis), as glare or an obstruction across the belt would hide them.
  // The belt is seen there. Virtual time only (the wall clock's frames are rendered ahead).
  std::uint64_t blind_from_frame = 0;
  std::uint64_t blind_frames = 0;
  double blind_from_x_mm = 0.0;
  double blind_to_x_mm = 0.0;
};

// Whether 1-based event `n` falls in the window [from, from + count) (from 0: never).
constexpr bool in_fault_window(std::uint64_t n, std::uint64_t from, std::uint64_t count) {
  return from != 0 && n >= from && n < from + count;
}

namespace detail {
class FramePump;
}

// How the simulated camera keeps time. Under virtual time it renders each frame when it is grabbed
// (the clock waits for it). On the wall clock (render_ahead) it behaves as a real camera: frame k is
// exposed at k / rate whatever the host does, made ahead by the simulator's own threads, and handed
// over `readout_ns` after its exposure; a frame the renderer could not make in time is dropped (a
// gap in the sequence numbers), never delivered late with the wrong time.
struct SimCameraTiming {
  bool render_ahead = false;
  plc_io::TimeNs readout_ns = plc_io::ns_from_ms(1);
  int frames_ahead = 3;  // frames made before they are taken, at most
};

// A camera at a fixed frame rate. grab() sleeps on the clock until the next exposure (a jump
// under virtual time, a real wait under wall time) and renders the line at that instant: the
// fixed view, or with `head` the view from the pose that head is at then. Like any camera's, its
// wait ends at the grab's timeout: a frame due later is not waited for (IoCode::timeout).
class SimCamera final : public camera::Camera {
 public:
  SimCamera(Line& line, plc_io::Clock& clock, SimFaults faults = {}, SimCameraTiming timing = {},
            SimPanTiltHead* head = nullptr);
  ~SimCamera() override;
  std::string name() const override { return "sim-camera"; }
  plc_io::IoStatus open() override;
  void close() override;
  camera::CameraInfo info() const override;
  plc_io::IoStatus grab(camera::Frame& out, plc_io::TimeNs timeout) override;
  camera::CameraStats stats() const override;
  // Frames lost because the renderer fell behind the wall clock (render_ahead only).
  std::uint64_t frames_dropped() const;

 private:
  plc_io::TimeNs exposure_of(std::uint64_t sequence) const;
  plc_io::TimeNs stall_ns() const;  // SimFaults' stall, for the frame it stalls
  plc_io::IoStatus grab_ahead(camera::Frame& out, plc_io::TimeNs timeout);

  Line& line_;
  plc_io::Clock& clock_;
  SimFaults faults_;
  SimCameraTiming timing_;
  std::unique_ptr<detail::FramePump> pump_;  // render_ahead, while open
  SimPanTiltHead* head_;  // renders from its pose (virtual time only: the pump renders the fixed view)
  bool open_ = false;
  std::uint64_t next_sequence_ = 0;
  camera::CameraStats stats_;
};

// The belt's travel and speed as an ideal encoder would report them (through speed changes).
// Its history is the line's whole motion: it answers for any instant since the start.
class SimBelt final : public plc_io::BeltPosition {
 public:
  explicit SimBelt(const Line& line, SimFaults faults = {}) : line_(line), faults_(faults) {}
  std::string name() const override { return "sim-belt"; }
  plc_io::IoStatus open() override { return plc_io::IoStatus::success(); }
  void close() override {}
  plc_io::IoStatus read(plc_io::TimeNs now, plc_io::BeltSample& out) override { return read_at(now, out); }
  plc_io::IoStatus read_at(plc_io::TimeNs t, plc_io::BeltSample& out) override;

 private:
  const Line& line_;
  SimFaults faults_;
};

// The reject arm: records where each part was when the arm struck (after its true latency).
class SimRejectArm final : public plc_io::RejectOutput {
 public:
  explicit SimRejectArm(Line& line, SimFaults faults = {}) : line_(line), faults_(faults) {}
  std::string name() const override { return "sim-reject-arm"; }
  plc_io::IoStatus open() override;
  void close() override { open_ = false; }
  plc_io::IoStatus pulse(plc_io::TimeNs now, plc_io::TimeNs length_ns) override;

 private:
  bool jammed(std::uint64_t pulse_number) const;
  Line& line_;
  SimFaults faults_;
  bool open_ = false;
  std::uint64_t pulses_ = 0;
};

// The confirmation sensor at the arm: one activation `delay_ns` after each strike the arm
// really made (a jammed arm makes none).
class SimRejectConfirm final : public plc_io::ConfirmInput {
 public:
  explicit SimRejectConfirm(const Line& line, SimFaults faults = {}, plc_io::TimeNs delay_ns = plc_io::ns_from_ms(5))
      : line_(line), faults_(faults), delay_ns_(delay_ns) {}
  std::string name() const override { return "sim-reject-confirm"; }
  plc_io::IoStatus open() override;
  void close() override { open_ = false; }
  plc_io::IoStatus poll(plc_io::TimeNs now, std::vector<plc_io::TimeNs>& edges) override;

 private:
  const Line& line_;
  SimFaults faults_;
  plc_io::TimeNs delay_ns_;
  bool open_ = false;
  std::size_t seen_ = 0;  // strikes already reported
};

// A part sensor (a light barrier across the belt) at belt x `x_mm` (from the optical axis at
// home, upstream negative): one activation as each part's leading edge reaches it. What a real
// line's upstream sensor tells the head on the inspection camera (part_sensor in the line file).
class SimPartSensor final : public plc_io::ConfirmInput {
 public:
  SimPartSensor(const Line& line, double x_mm) : line_(line), x_mm_(x_mm) {}
  std::string name() const override { return "sim-part-sensor"; }
  plc_io::IoStatus open() override;
  void close() override { open_ = false; }
  plc_io::IoStatus poll(plc_io::TimeNs now, std::vector<plc_io::TimeNs>& edges) override;

 private:
  const Line& line_;
  double x_mm_;
  bool open_ = false;
  std::vector<double> edge_travel_mm_;  // each part's, in the order they reach the sensor
  std::size_t seen_ = 0;
};

}  // namespace cell::sim
