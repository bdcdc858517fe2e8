#pragma once
// The belt of a recording: answers travel at any instant from the sidecar's (exposure time, belt
// travel) pairs, so a replay places every frame, and every reject, where the recorded run did.
//
// It lives in cell/camera because it reads the camera layer's sidecar; it implements
// plc_io::BeltPosition unchanged, so the loop and the actuator take it like any encoder.
#include <string>
#include <vector>

#include "cell/camera/sidecar.hpp"
#include "plc_io/belt_position.hpp"

namespace cell::camera {

class RecordedBelt final : public plc_io::BeltPosition {
 public:
  // Throws std::invalid_argument when the records carry no belt travel.
  explicit RecordedBelt(std::vector<SidecarRecord> records);

  std::string name() const override { return "recorded belt"; }
  plc_io::IoStatus open() override { return plc_io::IoStatus::success(); }
  void close() override {}
  // At a recorded exposure time: that frame's travel exactly. Between two: linear. Before the
  // first or after the last: the nearest segment's speed carries on (one frame: standing still).
  // speed_mm_s is the slope of the segment used. Thread-safe (read-only).
  plc_io::IoStatus read(plc_io::TimeNs now, plc_io::BeltSample& out) override;
  // The record is the whole history: a past instant is answered as any other.
  plc_io::IoStatus read_at(plc_io::TimeNs t, plc_io::BeltSample& out) override { return read(t, out); }

 private:
  std::vector<plc_io::TimeNs> times_;
  std::vector<double> travel_mm_;
};

}  // namespace cell::camera
