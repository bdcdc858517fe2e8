#pragma once
// The pan/tilt head in the running cell: each cycle it gives the aim controller the accepted parts
// still on the belt (from the loop's verdicts), the belt travel and speed at the last frame's
// exposure, the head's pose read back at that exposure and, when a head camera sees it, where the
// followed part is in that camera's frame; then it sends the controller's command to the head.
//
// It lives in cell/line beside the loop, not in cell/services: it runs on the frame thread once
// per cycle, as part of the line's own work (seed 001's loop keeps the camera on good parts), and
// the run's table (report.hpp) reports its figures; a service layer above would make the table
// depend upward.
//
// A head that stops answering (pose or command times out, or the driver fails otherwise) is the
// head fault: logged once per episode (logger "head"), counted, the controller told
// (head_ok = false: the follow ends, nothing is sent), and the cell keeps inspecting with its
// fixed camera. It clears by itself when the head answers again; the controller then sends it home.
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "calibration/head_geometry.hpp"
#include "cell/line/cell_loop.hpp"
#include "cell/tracking/aim_controller.hpp"
#include "plc_io/belt_position.hpp"
#include "plc_io/confirm_input.hpp"
#include "plc_io/pan_tilt_head.hpp"

namespace cell::line {

// Where the head camera sees the followed part's centre in its frame exposed at `t` (undistorted
// px), or nothing when it does not. On a real line: the head camera's own detection. On the
// simulated line: the simulator's truth through the head geometry at the head's true pose (its view
// is rendered only for a recording, cell/app/head_recording.hpp).
using HeadSighting =
    std::function<std::optional<tracking::AimSighting>(const tracking::AimPart& part, plc_io::TimeNs t)>;

// With the inspection camera on the head: the belt travel at which the next part to inspect enters
// the inspection camera's view at home, as of the belt travel given (a travel already passed: a
// part is entering now), or nothing when none is known. On a real line: an upstream part sensor.
// On the simulated line: the simulator's truth (the parts still to come, as a sensor would see them).
using NextEntry = std::function<std::optional<double>(double travel_mm)>;

// The next entry from a part sensor upstream of the inspection camera's view (a light barrier on
// a GPIO line or a discrete input of remote I/O: edge inputs like the reject confirmation's), polled
// at each call on the frame thread. Each activation is a part's leading edge at the sensor: it
// enters the view at home once the belt has moved `upstream_mm` more. An entry stays the next one
// until the part's centre is past the trigger line (`held_mm` after its entry), since the loop then
// waits for its verdict in view. An edge stamped with the poll itself (a polled input) may have come
// at any time since the previous poll: the earliest is taken. A sensor that fails, or an edge the
// belt cannot place, is taken as a part entering now (the head stays home), and a failing sensor is
// logged once per episode (logger "head").
NextEntry sensor_next_entry(plc_io::ConfirmInput& sensor, plc_io::BeltPosition& belt, const plc_io::Clock& clock,
                            double upstream_mm, double held_mm);

// One update of the controller, for a recording of the follow (`cell run --record`): the frame it
// was made for, the pose read back at its exposure, and what the controller made of it.
struct HeadSample {
  std::uint64_t frame = 0;  // the frame's sequence number
  plc_io::TimeNs exposure = 0;
  double travel_mm = 0.0;
  bool head_ok = true;
  plc_io::PanTiltPose pose;
  tracking::AimOutput out;
  std::optional<std::uint64_t> seq;  // the followed part: out.target_seq, or the one whose follow just ended
  double follow_dt_s = 0.0;          // follow time this update added to the table (AimStats::follow_s)
};
// Called once per update, before the command goes to the head (a simulated head is still at the
// pose of the exposure then), on the frame thread.
using HeadObserver = std::function<void(const HeadSample&)>;

// The head as the PLC sees it (docs/modbus-register-map.md: head registers).
struct HeadSnapshot {
  bool present = false;
  tracking::HeadState state = tracking::HeadState::idle;
  plc_io::PanTiltPose pose;  // read back at the last cycle (the last good one while in fault)
  std::optional<std::uint64_t> followed_seq;
  bool fault = false;
  std::uint64_t faults = 0;  // episodes
};

// The run's table: the controller's figures and the head's faults.
struct HeadReport {
  std::string law, arrangement;
  tracking::AimStats aim;
  std::uint64_t faults = 0;             // episodes of a head that did not answer
  std::uint64_t commands_refused = 0;   // commands the driver refused (outside its limits)
  std::uint64_t sightings = 0;          // cycles the followed part was seen by the head camera
  std::uint64_t following_at_end = 0;   // a follow the run's end cut short (1 per batch at most)
  HeadReport& operator+=(const HeadReport& o);
};

class HeadFollower {
 public:
  HeadFollower(plc_io::PanTiltHead& head, tracking::AimConfig config, const calibration::HeadGeometry& geometry,
               HeadSighting sighting = {});

  // Every verdict, from the loop's event sink (the frame thread): accepted parts may be followed.
  void on_verdict(const PartEvent& e);
  // Once per cycle, after the loop's: the last placed frame and the belt speed. The pose is read
  // at the frame's exposure (or taken from the frame, when the loop read it: the inspection camera
  // on the head); the command goes out as of when the loop had processed the frame. With the
  // inspection camera on the head, a part the frame's view still waits to judge keeps the head
  // home, and the next entry sets the deadline of every follow.
  void cycle(const CellLoop::PlacedFrame& frame, double speed_mm_s);
  void cycle(const CellLoop& loop);  // the same, from the loop

  void set_observer(HeadObserver o) { observer_ = std::move(o); }
  void set_next_entry(NextEntry e) { next_entry_ = std::move(e); }
  // The loop's bound on the belt's travel between two frames at home (LoopConfig::
  // head_away_window_mm): the head is home again before the belt has moved that far since the last
  // frame at home, whatever the next entry says (0: no bound).
  void set_away_window(double mm) { away_window_mm_ = mm; }

  HeadSnapshot snapshot() const { return snapshot_; }
  HeadReport report() const;
  const tracking::AimController& controller() const { return controller_; }

 private:
  void note_fault(const std::string& why);
  void note_answer();
  void forget_departed(double travel_mm);

  plc_io::PanTiltHead& head_;
  tracking::AimController controller_;
  HeadSighting sighting_;
  NextEntry next_entry_;
  double away_window_mm_ = 0.0;
  std::optional<double> home_travel_mm_;  // at the last frame inspected at home
  HeadObserver observer_;
  std::vector<tracking::AimPart> accepted_;  // in verdict order
  std::optional<plc_io::TimeNs> last_exposure_;
  HeadSnapshot snapshot_;
  HeadReport report_;
};

}  // namespace cell::line
