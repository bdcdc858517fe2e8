#include "cell/tracking/tracker.hpp"

#include <algorithm>
#include <cmath>
#include <tuple>

namespace cell::tracking {
namespace {

void absorb(Track& t, const Observation& o, double u_mm) {
  // Running mean of the fixed coordinate: every view refines where the part sits on the belt.
  const double n = static_cast<double>(t.views);
  t.u_mm = (t.u_mm * n + u_mm) / (n + 1.0);
  t.y_mm = (t.y_mm * n + o.y_mm) / (n + 1.0);
  if (o.whole_in_view || t.whole_views == 0) {
    t.length_mm = o.length_mm;
    t.width_mm = o.width_mm;
  }
  ++t.views;
  if (o.whole_in_view) ++t.whole_views;
  t.missed = 0;
}

void absorb_away(Track& t, const Observation& o, double u_mm) {
  const double n = static_cast<double>(t.away_views++);
  t.away_u_mm = (t.away_u_mm * n + u_mm) / (n + 1.0);
  t.away_y_mm = (t.away_y_mm * n + o.y_mm) / (n + 1.0);
  t.missed = 0;
  if (t.views > 0) return;
  t.u_mm = t.away_u_mm;  // not seen at home yet: the away views are all there is
  t.y_mm = t.away_y_mm;
  if (o.whole_in_view || t.length_mm <= 0) {
    t.length_mm = o.length_mm;
    t.width_mm = o.width_mm;
  }
}

void absorb(Track& t, const Observation& o, double u_mm, View view) {
  if (view == View::away) {
    absorb_away(t, o, u_mm);
  } else {
    absorb(t, o, u_mm);  // a track started away: its first view at home replaces the away placing
  }
}

}  // namespace

std::vector<std::uint64_t> Tracker::update(const std::vector<Observation>& observations,
                                           double travel_mm, View view) {
  // Greedy nearest-pair assignment: every (track, observation) pair within the gate, closest first.
  std::vector<std::tuple<double, std::size_t, std::size_t>> pairs;
  for (std::size_t ti = 0; ti < tracks_.size(); ++ti) {
    for (std::size_t oi = 0; oi < observations.size(); ++oi) {
      const double du = observations[oi].x_mm - travel_mm - tracks_[ti].u_mm;
      const double dy = observations[oi].y_mm - tracks_[ti].y_mm;
      const double d = std::hypot(du, dy);
      if (d <= params_.gate_mm) pairs.emplace_back(d, ti, oi);
    }
  }
  std::sort(pairs.begin(), pairs.end());
  std::vector<std::uint64_t> ids(observations.size(), 0);
  std::vector<bool> track_taken(tracks_.size(), false);
  for (const auto& [d, ti, oi] : pairs) {
    if (track_taken[ti] || ids[oi] != 0) continue;
    track_taken[ti] = true;
    ids[oi] = tracks_[ti].id;
    absorb(tracks_[ti], observations[oi], observations[oi].x_mm - travel_mm, view);
  }
  for (std::size_t ti = 0; view == View::home && ti < track_taken.size(); ++ti) {
    if (!track_taken[ti]) ++tracks_[ti].missed;
  }
  for (std::size_t oi = 0; oi < observations.size(); ++oi) {
    if (ids[oi] != 0) continue;
    Track t;
    t.id = next_id_++;
    absorb(t, observations[oi], observations[oi].x_mm - travel_mm, view);
    ids[oi] = t.id;
    tracks_.push_back(t);
  }
  return ids;
}

std::vector<Track> Tracker::take_departed(double travel_mm) {
  std::vector<Track> gone;
  auto departed = [&](const Track& t) {
    const bool left_view = t.x_at(travel_mm) - t.length_mm / 2.0 > params_.view_exit_x_mm;
    return left_view || t.missed > params_.max_missed_frames;
  };
  for (const Track& t : tracks_) {
    if (departed(t)) gone.push_back(t);
  }
  std::erase_if(tracks_, departed);
  return gone;
}

const Track* Tracker::find(std::uint64_t id) const {
  for (const Track& t : tracks_) {
    if (t.id == id) return &t;
  }
  return nullptr;
}

}  // namespace cell::tracking
