#pragma once
// Keeps the pan/tilt camera on a good part (seed 001: the camera follows each accepted product
// along the belt) without costing an inspection (a part that leaves unjudged because the camera
// was away is a defect of this controller).
//
// Target: among the accepted parts the head's camera has in view, either the seed's rule (the
// largest, seed 000's "bounding box containing the largest area") or, by default, the one with the
// longest remaining follow window (the time until it leaves the head's reach or the head must go
// home): it gives the longest follows and so the most verdicts watched to the end of reach.
//
// Laws:
// - region_division (seed 000): the tolerance area, a quarter of the frame's width and of its
//   height around the centre (1/16 of the frame), and the active areas around it, rectangles of
//   the same size tiling the rest of the frame (the seed's A, B, C by ring). While the target's
//   centre is in the tolerance area the head holds; in an active rectangle the head makes one
//   discrete move that brings that rectangle into the tolerance area's place, and decides again
//   once it has arrived.
// - predictive: the part's belt coordinate (corrected by what each frame sees of it) and the belt
//   speed give where it will be at the next exposure; the head is sent there at the speed that
//   arrives in time, within its angle, speed and acceleration limits.
//
// Inspection first: with the inspection camera on the head (the seed's arrangement) the head
// returns to its inspection pose in time for the next part entering the zone (the caller says
// when that is, from what the camera or an upstream sensor saw) or at once when a part in the
// zone still waits for its verdict. A follow starts only with the head at home. With a
// fixed inspection camera and a second camera on the head
// (follow_camera), the same controller follows accepted parts downstream and waits at its home
// pose, with no deadline.
//
// Pure: time, belt travel, speed, the head's pose and the parts come in as arguments.
#include <cstdint>
#include <optional>
#include <span>

#include "calibration/head_geometry.hpp"
#include "plc_io/pan_tilt_head.hpp"

namespace cell::tracking {

enum class AimLaw { region_division, predictive };
enum class TargetRule { largest, longest_window };
enum class Arrangement { inspection_on_head, follow_camera };
enum class HeadState { idle, following, returning, fault };
enum class FollowEnd { none, end_of_reach, inspection, lost, fault };

const char* to_string(AimLaw v);
const char* to_string(TargetRule v);
const char* to_string(Arrangement v);
const char* to_string(HeadState v);
const char* to_string(FollowEnd v);

struct AimConfig {
  AimLaw law = AimLaw::predictive;
  TargetRule rule = TargetRule::longest_window;
  Arrangement arrangement = Arrangement::inspection_on_head;
  plc_io::PanTiltPose home;  // the inspection pose (or the follow camera's waiting pose)
  plc_io::PanTiltLimits limits;
  int image_width_px = 640;
  int image_height_px = 480;
  double tolerance_fraction = 0.25;  // of the width and of the height, around the centre
  double head_lag_s = 0.02;          // command to motion
  double return_margin_s = 0.05;     // home this long before the next part enters
  double min_follow_s = 0.3;         // a follow shorter than this is not started
  double correction_gain = 0.5;      // share of the seen belt-coordinate error taken per frame
  double settle_deg = 0.2;           // region division: the head has arrived within this
  double lost_after_s = 1.0;         // a followed part not seen this long is given up; 0: never
};

// An accepted part the head may follow, in the belt frame (x of the centre = u_mm + travel).
struct AimPart {
  std::uint64_t seq = 0;  // the verdict's sequence number
  double u_mm = 0.0;
  double y_mm = 0.0;
  double length_mm = 0.0;
  double width_mm = 0.0;
};

// Where the followed part's centre was found in the head camera's frame (undistorted px).
struct AimSighting {
  std::uint64_t seq = 0;
  double x_px = 0.0;
  double y_px = 0.0;
};

struct AimInput {
  double t_s = 0.0;          // the frame's exposure
  double travel_mm = 0.0;    // belt travel at the exposure
  double speed_mm_s = 0.0;   // belt speed
  plc_io::PanTiltPose pose;  // the head's pose at the exposure (read back)
  bool head_ok = true;       // false: the head did not answer
  std::span<const AimPart> accepted;  // accepted parts still on the belt
  bool inspection_pending = false;    // a part in the zone waits for its verdict
  // Belt travel at which the next part to inspect enters the zone (inspection_on_head); none known
  // = no deadline.
  std::optional<double> next_entry_travel_mm;
  std::optional<AimSighting> sighting;  // the followed part in this frame, when found
};

struct AimOutput {
  HeadState state = HeadState::idle;
  std::optional<std::uint64_t> target_seq;
  std::optional<plc_io::PanTiltCommand> command;  // nothing to send when absent
  FollowEnd ended = FollowEnd::none;               // a follow ended at this update, and why
  // The followed part's offset from the image centre in this frame (seen, else predicted), px.
  std::optional<double> error_x_px, error_y_px;
  bool inside_tolerance = false;
};

// What the run's table reports (time-weighted over follow time).
struct AimStats {
  double follow_s = 0.0;
  double inside_tolerance_s = 0.0;
  double error_sum_sq_px2 = 0.0;  // over the followed frames with an error
  double error_max_px = 0.0;
  std::uint64_t error_frames = 0;
  std::uint64_t follows = 0;
  std::uint64_t followed_to_end_of_reach = 0;
  std::uint64_t ended_for_inspection = 0;
  std::uint64_t lost = 0;
  double error_rms_px() const;
  double inside_share() const;  // of follow time
};

class AimController {
 public:
  AimController(AimConfig config, const calibration::HeadGeometry& head);

  AimOutput update(const AimInput& in);

  HeadState state() const { return state_; }
  const AimStats& stats() const { return stats_; }
  const AimConfig& config() const { return config_; }
  // The belt x beyond which the head cannot centre a part on the belt's centre line.
  double reach_end_x_mm() const { return reach_end_x_mm_; }
  // How long the head needs from `from` to its home pose (lag + slowest axis, trapezoid profile).
  double return_time_s(plc_io::PanTiltPose from) const;

 private:
  struct Follow {
    std::uint64_t seq = 0;
    double u_mm = 0.0, y_mm = 0.0;
    double last_seen_s = 0.0;
  };

  double time_left_s(const AimInput& in) const;
  std::optional<Follow> choose(const AimInput& in, double time_left) const;
  bool in_view(const AimInput& in, const AimPart& p) const;
  void end_follow(FollowEnd why, AimOutput& out);
  void correct(const AimInput& in);
  std::optional<calibration::AimPose> aim(double x_mm, double y_mm, plc_io::PanTiltPose from) const;
  void predictive(const AimInput& in, AimOutput& out);
  void region_division(const AimInput& in, AimOutput& out);
  void go_home(const AimInput& in, AimOutput& out);
  void measure(const AimInput& in, AimOutput& out);
  void note_error(const AimOutput& out, double dt);
  void emit(const plc_io::PanTiltCommand& c, AimOutput& out);

  AimConfig config_;
  calibration::HeadModel head_;
  double reach_end_x_mm_ = 0.0;
  double back_from_reach_s_ = 0.0;  // return_time_s() from the end of reach
  HeadState state_ = HeadState::idle;
  std::optional<Follow> follow_;
  std::optional<plc_io::PanTiltCommand> last_command_;
  std::optional<double> last_t_s_;
  double period_s_ = 0.1;  // the update period, measured
  AimStats stats_;
};

}  // namespace cell::tracking
