#include "cell/line/head_follow.hpp"

#include <algorithm>
#include <deque>
#include <memory>

#include "plc_io/log.hpp"

namespace cell::line {

NextEntry sensor_next_entry(plc_io::ConfirmInput& sensor, plc_io::BeltPosition& belt, const plc_io::Clock& clock,
                            double upstream_mm, double held_mm) {
  struct Sensed {
    std::deque<double> entries;  // the belt travel at which each sensed part enters, in order
    std::vector<plc_io::TimeNs> edges;
    std::optional<plc_io::TimeNs> last_poll;
    bool failing = false;
  };
  auto st = std::make_shared<Sensed>();
  return [&sensor, &belt, &clock, upstream_mm, held_mm, st](double travel_mm) -> std::optional<double> {
    const plc_io::TimeNs now = clock.now();
    st->edges.clear();
    if (const plc_io::IoStatus polled = sensor.poll(now, st->edges); !polled.ok()) {
      if (!st->failing)
        plc_io::logger("head")->error("part sensor '{}' failed: {}; the head stays home", sensor.name(), polled.message);
      st->failing = true;
      return travel_mm;
    }
    if (st->failing) plc_io::logger("head")->info("part sensor '{}' answers again", sensor.name());
    st->failing = false;
    for (const plc_io::TimeNs t : st->edges) {
      const plc_io::TimeNs at = (t >= now && st->last_poll) ? *st->last_poll : t;
      plc_io::BeltSample b;
      st->entries.push_back(belt.read_at(at, b).ok() ? b.travel_mm + upstream_mm : travel_mm);
    }
    st->last_poll = now;
    while (!st->entries.empty() && travel_mm > st->entries.front() + held_mm) st->entries.pop_front();
    if (st->entries.empty()) return std::nullopt;
    return st->entries.front();
  };
}

HeadReport& HeadReport::operator+=(const HeadReport& o) {
  if (law.empty()) law = o.law;
  if (arrangement.empty()) arrangement = o.arrangement;
  aim.follow_s += o.aim.follow_s;
  aim.inside_tolerance_s += o.aim.inside_tolerance_s;
  aim.error_sum_sq_px2 += o.aim.error_sum_sq_px2;
  aim.error_max_px = std::max(aim.error_max_px, o.aim.error_max_px);
  aim.error_frames += o.aim.error_frames;
  aim.follows += o.aim.follows;
  aim.followed_to_end_of_reach += o.aim.followed_to_end_of_reach;
  aim.ended_for_inspection += o.aim.ended_for_inspection;
  aim.lost += o.aim.lost;
  faults += o.faults;
  commands_refused += o.commands_refused;
  sightings += o.sightings;
  following_at_end += o.following_at_end;
  return *this;
}

HeadFollower::HeadFollower(plc_io::PanTiltHead& head, tracking::AimConfig config,
                           const calibration::HeadGeometry& geometry, HeadSighting sighting)
    : head_(head), controller_(config, geometry), sighting_(std::move(sighting)) {
  snapshot_.present = true;
  snapshot_.pose = config.home;
  report_.law = tracking::to_string(config.law);
  report_.arrangement = tracking::to_string(config.arrangement);
}

void HeadFollower::on_verdict(const PartEvent& e) {
  if (!e.verdict.accept) return;
  accepted_.push_back({e.sequence, e.belt_u_mm, e.y_mm, e.size_along_mm, e.size_across_mm});
}

// A part past the end of the head's reach by its own length can never be followed again.
void HeadFollower::forget_departed(double travel_mm) {
  const double beyond = controller_.reach_end_x_mm();
  std::erase_if(accepted_, [&](const tracking::AimPart& p) {
    return p.u_mm + travel_mm - p.length_mm > beyond;
  });
}

void HeadFollower::note_fault(const std::string& why) {
  if (!snapshot_.fault) {
    ++report_.faults;
    plc_io::logger("head")->error("head '{}' does not answer: {}; the cell keeps inspecting without it",
                                  head_.name(), why);
  }
  snapshot_.fault = true;
  snapshot_.faults = report_.faults;
}

void HeadFollower::note_answer() {
  if (snapshot_.fault) plc_io::logger("head")->info("head '{}' answers again", head_.name());
  snapshot_.fault = false;
}

void HeadFollower::cycle(const CellLoop& loop) {
  if (const auto f = loop.last_placed_frame()) cycle(*f, loop.belt_speed_mm_s());
}

void HeadFollower::cycle(const CellLoop::PlacedFrame& frame, double speed_mm_s) {
  // One update per frame: a cycle without a new frame (a fault, a grab that timed out) adds nothing.
  if (last_exposure_ && frame.exposure <= *last_exposure_) return;
  const double frame_s = last_exposure_ ? plc_io::s_from_ns(frame.exposure - *last_exposure_) : 0.0;
  last_exposure_ = frame.exposure;
  forget_departed(frame.travel_mm);
  tracking::AimInput in;
  in.t_s = plc_io::s_from_ns(frame.exposure);
  in.travel_mm = frame.travel_mm;
  in.speed_mm_s = speed_mm_s;
  in.accepted = accepted_;
  in.inspection_pending = frame.unjudged_in_view;
  if (next_entry_) in.next_entry_travel_mm = next_entry_(frame.travel_mm);
  if (frame.head_read && frame.inspected) home_travel_mm_ = frame.travel_mm;
  if (away_window_mm_ > 0 && home_travel_mm_) {
    // Margin: one frame's travel, since the loop sees home only at the next exposure.
    const double bound = *home_travel_mm_ + away_window_mm_ - std::max(0.0, speed_mm_s) * frame_s;
    in.next_entry_travel_mm = std::min(in.next_entry_travel_mm.value_or(bound), bound);
  }
  in.pose = frame.head_pose;
  const plc_io::IoStatus st = frame.head_read ? *frame.head_read : head_.pose(frame.exposure, in.pose);
  in.head_ok = st.ok();
  if (st.ok()) {
    note_answer();
    snapshot_.pose = in.pose;
  } else {
    note_fault(st.message);
  }
  if (in.head_ok && sighting_ && snapshot_.followed_seq) {
    const auto p = std::find_if(accepted_.begin(), accepted_.end(),
                                [&](const tracking::AimPart& a) { return a.seq == *snapshot_.followed_seq; });
    if (p != accepted_.end()) in.sighting = sighting_(*p, frame.exposure);
    if (in.sighting) ++report_.sightings;
  }
  const double followed_before_s = controller_.stats().follow_s;
  const tracking::AimOutput out = controller_.update(in);
  if (observer_) {
    HeadSample s{frame.sequence, frame.exposure, frame.travel_mm, in.head_ok, in.pose, out, out.target_seq,
                 controller_.stats().follow_s - followed_before_s};
    if (!s.seq && s.follow_dt_s > 0) s.seq = snapshot_.followed_seq;
    observer_(s);
  }
  snapshot_.state = out.state;
  snapshot_.followed_seq = out.target_seq;
  if (!out.command) return;
  const plc_io::IoStatus sent = head_.command(frame.processed_at, *out.command);
  if (sent.code == plc_io::IoCode::config) {
    ++report_.commands_refused;
    plc_io::logger("head")->warn("head '{}' refused a command: {}", head_.name(), sent.message);
  } else if (!sent.ok()) {
    note_fault(sent.message);
  }
}

HeadReport HeadFollower::report() const {
  HeadReport r = report_;
  r.aim = controller_.stats();
  r.following_at_end = snapshot_.state == tracking::HeadState::following ? 1 : 0;
  return r;
}

}  // namespace cell::line
