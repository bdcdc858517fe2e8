#pragma once
// Keeps each part's identity across frames in belt millimetres. A part seen at x_mm (from the
// optical axis) when the belt had travelled T mm has the belt-fixed coordinate u = x_mm - T; later
// it is at u + travel. Association is by that fixed coordinate, so it holds at any belt speed and
// through belt stops. Pure: observations and belt travel come in as arguments.
#include <cstdint>
#include <vector>

namespace cell::tracking {

struct Observation {
  double x_mm = 0.0;         // part centre along the belt, from the optical axis, at capture
  double y_mm = 0.0;         // across the belt
  double length_mm = 0.0;    // extent along the belt
  double width_mm = 0.0;     // extent across the belt
  bool whole_in_view = false;
};

struct TrackerParams {
  double gate_mm = 8.0;           // max distance between prediction and observation to associate
  double view_exit_x_mm = 110.0;  // the downstream edge of the view: a part past it has left
  int max_missed_frames = 30;     // a track not seen this many frames while in view is dropped
};

struct Track {
  std::uint64_t id = 0;
  double u_mm = 0.0;  // belt-fixed coordinate of the centre (x at zero travel)
  double y_mm = 0.0;
  double length_mm = 0.0;
  double width_mm = 0.0;
  int views = 0;        // frames it was seen in
  int whole_views = 0;  // frames it was wholly in view
  int missed = 0;
  // Views of another stretch of belt (the inspection camera on a head away from home), mapped
  // through the head's pose: they confirm the part and say where it is, and are kept apart from
  // the views above, which alone place it (and aim its reject).
  int away_views = 0;
  double away_u_mm = 0.0;  // their mean fixed coordinate
  double away_y_mm = 0.0;
  double x_at(double travel_mm) const { return u_mm + travel_mm; }
  double leading_edge_u_mm() const { return u_mm + length_mm / 2.0; }
};

// Where a frame's observations come from: the tracker's own view, or a view elsewhere on the belt
// (the camera on a head away from home), where a track not seen is not missed (it may be out of
// that view) and an observation confirms a track without moving it (see Track::away_views).
enum class View { home, away };

class Tracker {
 public:
  explicit Tracker(TrackerParams params = {}) : params_(params) {}

  // Associates this frame's observations with the live tracks (nearest first, within the gate)
  // and starts new tracks for the rest. Returns, per observation, the id of its track. A track
  // started away is placed by its away views until it is seen at home.
  std::vector<std::uint64_t> update(const std::vector<Observation>& observations, double travel_mm,
                                    View view = View::home);

  // Removes and returns the tracks whose trailing edge has passed the view's exit at `travel_mm`,
  // and those lost for too many frames while in view.
  std::vector<Track> take_departed(double travel_mm);

  const std::vector<Track>& live() const { return tracks_; }
  const Track* find(std::uint64_t id) const;

 private:
  TrackerParams params_;
  std::vector<Track> tracks_;
  std::uint64_t next_id_ = 1;
};

}  // namespace cell::tracking
