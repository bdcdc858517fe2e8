#include "cell/line/cell_loop.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <utility>

#include <fmt/format.h>

#include "cell/vision/part_blobs.hpp"
#include "plc_io/log.hpp"

namespace cell::line {
namespace {

double wall_ms() {
  using namespace std::chrono;
  return duration<double, std::milli>(steady_clock::now().time_since_epoch()).count();
}

tracking::Observation observe(const vision::Blob& b, const calibration::PixelMapper& m, cv::Size image,
                              double part_x_px, double part_y_px) {
  const cv::Rect& r = b.box_px;
  const double cx = vision::centre_along(r.x, r.x + r.width, image.width, part_x_px);
  const double cy = vision::centre_along(r.y, r.y + r.height, image.height, part_y_px);
  const auto mm = m.to_belt_mm({cx, cy});
  const double ppm = m.frame().px_per_mm;
  return {mm.x_mm, mm.y_mm, r.width / ppm, r.height / ppm, !b.touches_edge};
}

// The recipe's part in the image's pixels, for the vision layer's part geometry.
vision::PartFootprint footprint_of(const recipes::Recipe& r, double px_per_mm) {
  vision::PartSize size;
  size.along_px = r.size_x_mm * px_per_mm;
  size.across_px = r.size_y_mm * px_per_mm;
  size.tolerance_px = r.size_tolerance_mm * px_per_mm;
  size.angle_min_deg = r.angle_min_deg;
  size.angle_max_deg = r.angle_max_deg;
  return vision::footprint_of(size);
}

// Where the caliper may look for the end of the part in `pieces[i]`. A blob shorter than the
// recipe's shortest part is not the whole part (its bare end fades into the belt, or the image cuts
// it): the part may end as far as the longest part reaches from the blob's upstream end, since the
// blob lies within the part. The next blob downstream, beside it on the belt, bounds the search.
EdgeReach reach_of(const std::vector<vision::Blob>& pieces, std::size_t i, const vision::PartFootprint& f,
                   double shortest_px) {
  EdgeReach reach;
  const cv::Rect& box = pieces[i].box_px;
  if (f.width_px > 0 && box.width < shortest_px)
    reach.part_may_end_x_px = box.x + static_cast<int>(std::ceil(f.width_px)) - 1;
  for (std::size_t j = 0; j < pieces.size(); ++j) {
    const cv::Rect& other = pieces[j].box_px;
    const bool beside = other.y < box.y + box.height && box.y < other.y + other.height;
    if (j == i || !beside || other.x < box.x + box.width) continue;
    reach.next_part_x_px = std::min(reach.next_part_x_px.value_or(other.x), other.x);
  }
  return reach;
}

calibration::Calibration as_calibration(const calibration::BeltFrame& frame, const calibration::Intrinsics& lens,
                                        const calibration::HeadGeometry& head) {
  calibration::Calibration c;
  c.head = head;
  c.belt_frame.present = true;
  c.belt_frame.frame = frame;
  c.intrinsics = lens;
  return c;
}

plc_io::ActuatorConfig actuator_config(const LoopConfig& c) {
  plc_io::ActuatorConfig a;
  a.pulse_ns = plc_io::ns_from_ms(c.reject.pulse_ms);
  a.try_realtime_priority = c.actuation_realtime_priority;
  return a;
}

std::optional<plc_io::RejectConfirmWatcher> confirm_watcher(const Devices& d, const LoopConfig& c) {
  if (d.confirm == nullptr) return std::nullopt;
  return plc_io::RejectConfirmWatcher(plc_io::ConfirmConfig{c.confirm_window_ns});
}

}  // namespace

double Distribution::percentile(double p) const {
  if (samples_ms.empty()) return 0.0;
  std::vector<float> v = samples_ms;
  const auto k = static_cast<std::size_t>(std::llround(std::clamp(p, 0.0, 100.0) / 100.0 * static_cast<double>(v.size() - 1)));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

CellLoop::CellLoop(Devices devices, Inspector inspector, LoopConfig config, EventSink sink)
    : dev_(devices),
      inspector_(std::move(inspector)),
      config_(config),
      sink_(std::move(sink)),
      mapper_(as_calibration(config.frame, config.lens, config.head_geometry)),
      detector_(config.detector),
      tracker_(config.tracker),
      scheduler_(config.reject),
      actuator_(dev_.reject, dev_.clock, actuator_config(config), &dev_.belt),
      confirm_(confirm_watcher(dev_, config)) {
  active_recipe_number_ = inspector_.recipe().number;
  const double fps = dev_.camera.info().frame_rate_hz;
  // Rounded up: frame k + 1 is never due later than frame k's exposure plus one period.
  frame_period_ = fps > 0 ? static_cast<plc_io::TimeNs>(std::ceil(1e9 / fps)) : plc_io::ns_from_ms(10);
  camera_name_ = dev_.camera.name();
}

CellLoop::~CellLoop() { stop_threads(); }

Counters CellLoop::counters() const {
  std::lock_guard lock(mutex_);
  return counters_;
}

bool CellLoop::inspectable(const cv::Rect& blob, cv::Size image) const {
  // The whole template, with its ring of belt, must lie inside the frame: a part at the very edge
  // of the view is judged a frame later rather than on a clipped picture.
  const cv::Size t = inspector_.recipe().template_image.size();
  const int margin_x = std::max(4, (t.width - blob.width) / 2 + 4);
  const int margin_y = std::max(4, (t.height - blob.height) / 2 + 4);
  return blob.x >= margin_x && blob.y >= margin_y && blob.x + blob.width <= image.width - margin_x &&
         blob.y + blob.height <= image.height - margin_y;
}

void CellLoop::reset_counters() {
  std::lock_guard lock(mutex_);
  counters_ = Counters{};
}

void CellLoop::switch_recipe(Inspector next) {
  inspector_ = std::move(next);
  std::lock_guard lock(mutex_);
  active_recipe_number_ = inspector_.recipe().number;
  ++counters_.recipe_switches;
}

int CellLoop::active_recipe_number() const {
  std::lock_guard lock(mutex_);
  return active_recipe_number_;
}

void CellLoop::set_safe_state(bool safe) {
  std::lock_guard lock(mutex_);
  safe_state_ = safe;
}

bool CellLoop::safe_now() const { return safe_state_ || faults_.safe(); }

bool CellLoop::in_safe_state() const {
  std::lock_guard lock(mutex_);
  return safe_now();
}

LoopTiming CellLoop::timing() const {
  std::lock_guard lock(mutex_);
  return timing_;
}

void CellLoop::note_frames_dropped(std::uint64_t count) {
  std::lock_guard lock(mutex_);
  counters_.frames_dropped += count;
}

// A timing fault: the safe state from now until the belt has moved the hold further, whatever
// else happens meanwhile. Logged when it starts, not at every frame that prolongs it.
void CellLoop::enter_timing_fault(bool LoopFaults::*which, double travel_mm, const std::string& why) {
  const double hold = hold_mm();
  bool started = false;
  {
    std::lock_guard lock(mutex_);
    if (which != &LoopFaults::part_lost && !faults_.timing()) ++counters_.timing_faults;
    started = !(faults_.*which);
    faults_.*which = true;
    timing_safe_until_mm_ = std::max(timing_safe_until_mm_, travel_mm + hold);
  }
  if (started) plc_io::logger("line")->warn("{}: safe state (every part rejected) for the next {:.0f} mm of belt", why, hold);
}

void CellLoop::update_timing_faults(double travel_mm) {
  {
    std::lock_guard lock(mutex_);
    if (!faults_.held() || travel_mm < timing_safe_until_mm_) return;
    faults_.loop_behind = faults_.frames_lost = faults_.reject_late = faults_.part_lost = false;
  }
  plc_io::logger("line")->info("timing faults cleared: the loop kept up for the hold (worst frame lag meanwhile {:.1f} ms)",
                               worst_lag_ms_);
  worst_lag_ms_ = 0.0;
}

// Is the loop keeping up with the belt? Called for every frame before it is processed.
void CellLoop::check_timing(const camera::Frame& frame, const plc_io::BeltSample& belt) {
  const plc_io::TimeNs lag = dev_.clock.now() - frame.exposure;
  std::uint64_t gap = 0;
  if (last_frame_sequence_ && frame.sequence > *last_frame_sequence_ + 1) gap = frame.sequence - *last_frame_sequence_ - 1;
  // Incomplete frames took their sequence numbers too: they are counted as corrupt, not as dropped.
  gap -= std::min(gap, std::exchange(corrupt_since_frame_, 0));
  const double moved_mm = last_frame_travel_mm_ ? belt.travel_mm - *last_frame_travel_mm_ : 0.0;
  last_frame_sequence_ = frame.sequence;
  last_frame_travel_mm_ = belt.travel_mm;
  {
    std::lock_guard lock(mutex_);
    timing_.frame_lag.add(plc_io::ms_from_ns(lag));
    counters_.frames_dropped += gap;
    last_travel_mm_ = belt.travel_mm;
  }
  const plc_io::TimeNs bound = config_.max_frame_lag_ns > 0 ? config_.max_frame_lag_ns : 3 * frame_period_;
  if (lag > bound) {
    {
      std::lock_guard lock(mutex_);
      ++counters_.frames_late;
    }
    worst_lag_ms_ = std::max(worst_lag_ms_, plc_io::ms_from_ns(lag));
    enter_timing_fault(&LoopFaults::loop_behind, belt.travel_mm,
                       fmt::format("loop behind: frame {} processed {:.1f} ms after its exposure (bound {:.1f} ms)",
                                   frame.sequence, plc_io::ms_from_ns(lag), plc_io::ms_from_ns(bound)));
  }
  // (A hundredth of a mm over: frames exactly one window apart, the lowest rate accepted, are not a fault.)
  if (config_.whole_view_window_mm > 0 && moved_mm > config_.whole_view_window_mm + 0.01)
    enter_timing_fault(&LoopFaults::frames_lost, belt.travel_mm,
                       fmt::format("frames lost: camera '{}': {} missing before frame {}, the belt moved {:.1f} mm "
                                   "between two frames processed and a part may have crossed the zone unseen (at most "
                                   "{:.1f} mm)", camera_name_, gap, frame.sequence, moved_mm,
                                   config_.whole_view_window_mm));
  update_timing_faults(belt.travel_mm);
}

void CellLoop::set_reject_inhibit(bool inhibit) { actuator_.set_inhibit(inhibit); }

LoopFaults CellLoop::faults() const {
  std::lock_guard lock(mutex_);
  return faults_;
}

// The latched faults only: the held ones end with their safe hold, whoever asks.
void CellLoop::clear_faults() {
  std::lock_guard lock(mutex_);
  faults_.reject_confirm = faults_.reject_output = faults_.record = false;
  if (confirm_) confirm_->clear_fault();
}

void CellLoop::latch_record_fault(const std::string& why) {
  bool started = false;
  {
    std::lock_guard lock(mutex_);
    ++counters_.record_faults;
    started = !faults_.record;
    faults_.record = true;
  }
  if (started)
    plc_io::logger("line")->error("record fault: {}; safe state (every part rejected, rejects owed still fire) "
                                  "until the fault is cleared", why);
}

double CellLoop::expected_part_area_px() const {
  const auto& r = inspector_.recipe();
  const double ppm = config_.frame.px_per_mm;
  if (r.size_x_mm > 0 && r.size_y_mm > 0) return r.size_x_mm * r.size_y_mm * ppm * ppm;
  return static_cast<double>(r.template_image.total());
}

bool CellLoop::cycle() {
  camera::Frame frame;
  // One thread steps the camera and the actuation: a grab waits at most until the instant the
  // actuation has been serviced to, so no pulse falls due while the camera is waited for (a camera
  // that stays silent would otherwise carry the clock past a pulse's instant).
  const plc_io::TimeNs now = dev_.clock.now();
  const plc_io::TimeNs wait = serviced_until_ > now ? std::min(serviced_until_ - now, grab_wait()) : 0;
  const plc_io::IoStatus st = dev_.camera.grab(frame, wait);
  if (st.code == plc_io::IoCode::end_of_stream) return false;
  handle(st, frame, dev_.clock.now());
  service_actuation((st.ok() ? frame.exposure : dev_.clock.now()) + frame_period_);
  return true;
}

plc_io::TimeNs CellLoop::silence_bound() const {
  return config_.frame_timeout > 0 ? config_.frame_timeout : 3 * frame_period_;
}

// Exposure times are rounded to the nanosecond: frames exactly the watchdog's time apart are no
// silence.
bool CellLoop::silent_too_long(plc_io::TimeNs silent) const {
  constexpr plc_io::TimeNs kSlack = 1000;
  return silent > silence_bound() + kSlack;
}

double CellLoop::hold_mm() const {
  return config_.safe_hold_mm > 0 ? config_.safe_hold_mm : 2.0 * config_.tracker.view_exit_x_mm;
}

// Each wait is at most a frame period, whatever the watchdog: a camera that stops is then seen by
// handle() within the watchdog's time, not after the camera's own, longer, wait.
plc_io::TimeNs CellLoop::grab_wait() const { return std::min(silence_bound(), std::max<plc_io::TimeNs>(frame_period_, 1)); }

plc_io::IoStatus CellLoop::acquire(camera::Frame& frame, plc_io::TimeNs& returned_at) {
  const plc_io::IoStatus st = dev_.camera.grab(frame, grab_wait());
  returned_at = dev_.clock.now();
  return st;
}

void CellLoop::handle(const plc_io::IoStatus& grabbed, const camera::Frame& frame, plc_io::TimeNs returned_at) {
  plc_io::BeltSample belt;
  if (!grabbed.ok()) {
    // No frame: nothing new is judged, every part that leaves the view unjudged is rejected as
    // not_inspected, and past the watchdog the cell is in its safe state.
    note_camera_failure(grabbed, returned_at);
    const plc_io::TimeNs now = dev_.clock.now();
    if (belt_answered(dev_.belt.read(now, belt), now)) judge_departed(belt.travel_mm);
    return;
  }
  const double started = wall_ms();
  // The frame is placed at the belt's travel at its exposure, not at the instant it is processed.
  if (!belt_answered(dev_.belt.read_at(frame.exposure, belt), frame.exposure)) {
    last_frame_at_ = frame.exposure;  // the camera is fine; the frame cannot be placed, so it is dropped
    return;
  }
  note_frame_flowing(frame, belt.travel_mm);
  PlacedFrame placed;
  placed.exposure = placed.processed_at = frame.exposure;
  placed.travel_mm = belt.travel_mm;
  placed.sequence = frame.sequence;
  const bool at_home = head_at_home(frame, placed);
  {
    std::lock_guard lock(mutex_);
    belt_speed_mm_s_ = belt.speed_mm_s;
    last_placed_ = placed;
  }
  check_timing(frame, belt);
  check_head_absence(frame, belt.travel_mm, at_home);
  if (at_home) {
    process(frame, belt, started);
  } else {
    pass_away_frame(frame, belt, placed);
  }
  const bool unjudged = std::any_of(parts_.begin(), parts_.end(), [](const auto& kv) { return !kv.second.judged; });
  std::lock_guard lock(mutex_);
  timing_.processing.add(wall_ms() - started);
  last_placed_->processed_at = dev_.clock.now();
  last_placed_->unjudged_in_view = unjudged;
}

// The inspection camera on a head: its pose read back at the exposure. Away from home (or not
// answering) the frame shows another stretch of belt than the loop's belt frame maps: it is not
// inspected. The head's own fault is the follower's to report.
bool CellLoop::head_at_home(const camera::Frame& frame, PlacedFrame& placed) {
  if (dev_.head == nullptr) return true;
  placed.head_read = dev_.head->pose(frame.exposure, placed.head_pose);
  const plc_io::PanTiltPose& home = config_.head_home;
  const double tol = config_.head_home_tolerance_deg;
  placed.inspected = placed.head_read->ok() && std::abs(placed.head_pose.pan_deg - home.pan_deg) <= tol &&
                     std::abs(placed.head_pose.tilt_deg - home.tilt_deg) <= tol;
  return placed.inspected;
}

// Has the belt carried more than a part's stretch of whole views since the last frame at home? A
// part may then cross the zone unseen, and the cell cannot strike a part it never saw: the
// frames-lost fault (the safe state) tells the PLC, on the first frame past that stretch, while the
// head is still away (or its pose unreadable), and is held while the head stays away.
void CellLoop::check_head_absence(const camera::Frame& frame, double travel_mm, bool at_home) {
  if (dev_.head == nullptr || config_.head_away_window_mm <= 0) return;
  if (!last_home_travel_mm_) last_home_travel_mm_ = travel_mm;  // the run's start is the reference
  const double moved_mm = travel_mm - *last_home_travel_mm_;
  if (at_home) last_home_travel_mm_ = travel_mm;
  if (moved_mm > config_.head_away_window_mm + 0.01)
    enter_timing_fault(&LoopFaults::frames_lost, travel_mm,
                       fmt::format("head away: the belt moved {:.1f} mm since the last frame at home (frame {}); a "
                                   "part may cross the zone unseen (at most {:.1f} mm)",
                                   moved_mm, frame.sequence, config_.head_away_window_mm));
}

// A frame taken with the head away: counted, and nothing learnt from it by the detector's belt
// model or the inspection. With the pose at its exposure, its parts confirm the tracks. Every part
// still waiting for its verdict is marked: if it leaves unjudged, the head's absence is why. Parts
// leave by the belt's travel.
void CellLoop::pass_away_frame(const camera::Frame& frame, const plc_io::BeltSample& belt, const PlacedFrame& placed) {
  {
    std::lock_guard lock(mutex_);
    ++counters_.frames;
    ++counters_.frames_away;
  }
  detector_.resume_after_gap();
  for (LoopObserver* o : observers_) o->on_frame(frame);
  std::optional<FrameView> view;
  if (want_view_) view.emplace(FrameView{frame, belt.travel_mm, {}});
  if (mapper_.has_head() && placed.head_read && placed.head_read->ok()) track_away(frame, belt, placed.head_pose, view);
  for (auto& [id, p] : parts_)
    if (!p.judged) p.head_away = true;
  if (view)
    for (LoopObserver* o : observers_) o->on_view(*view);
  judge_departed(belt.travel_mm + std::max(0.0, belt.speed_mm_s) * plc_io::s_from_ns(frame_period_));
}

// The parts in a frame taken away, placed on the belt through the head's pose. The belt background
// was learnt at home: away, the frame is differenced against its own belt level. Only parts wholly
// in view are placed, and none past the view's exit (less a frame of belt and the tracker's gate):
// there its track has departed with its verdict given, and a new one would count it twice. The
// positions confirm the tracks without moving them: a part's centre, and the reject's aim, stay
// those of its views at home (Tracker::View::away).
void CellLoop::track_away(const camera::Frame& frame, const plc_io::BeltSample& belt, const plc_io::PanTiltPose& pose,
                          std::optional<FrameView>& view) {
  const std::vector<vision::Blob> kept = part_blobs(detector_.detect_against_belt_level(frame.image));
  const double last_x_mm = config_.tracker.view_exit_x_mm - config_.tracker.gate_mm -
                           std::max(0.0, belt.speed_mm_s) * plc_io::s_from_ns(frame_period_);
  std::vector<tracking::Observation> obs;
  std::vector<cv::Rect> boxes;
  for (const vision::Blob& b : kept) {
    if (b.touches_edge) continue;
    const auto o = observe_away(b, pose);
    if (!o || o->x_mm - o->length_mm / 2.0 > last_x_mm) continue;
    obs.push_back(*o);
    boxes.push_back(b.box_px);
  }
  const auto ids = tracker_.update(obs, belt.travel_mm, tracking::View::away);
  std::vector<PlacedFrame::AwaySighting> sightings;
  std::uint64_t first_seen_away = 0;
  for (std::size_t i = 0; i < ids.size(); ++i) {
    Pending& p = parts_[ids[i]];
    const tracking::Track* t = tracker_.find(ids[i]);
    if (t != nullptr && t->views == 0) {  // not seen at home yet: this is where it was last seen
      p.last_seen = frame.exposure;
      p.last_seen_travel_mm = belt.travel_mm;
    }
    if (!p.seen_away) ++first_seen_away;
    p.seen_away = true;
    sightings.push_back({ids[i], obs[i].x_mm, obs[i].y_mm});
    if (view) view->parts.push_back({ids[i], boxes[i], p.judged, false, p.sequence, p.verdict, p.score, {}});
  }
  std::lock_guard lock(mutex_);
  counters_.parts_seen_away += first_seen_away;
  if (last_placed_) last_placed_->away_parts = std::move(sightings);
}

// A blob's extent on the belt through the pose: its columns' edges and its rows' edges, each at the
// blob's middle. With a head whose pan axis runs across the belt, an image column is a line across
// the belt, so the extent along the belt is exact; across it, nearly so.
std::optional<tracking::Observation> CellLoop::observe_away(const vision::Blob& b, const plc_io::PanTiltPose& pose) const {
  const cv::Rect& r = b.box_px;
  const double left = r.x - 0.5, right = r.x + r.width - 0.5, top = r.y - 0.5, bottom = r.y + r.height - 0.5;
  const double mid_x = (left + right) / 2.0, mid_y = (top + bottom) / 2.0;
  const auto l = mapper_.to_belt_mm({left, mid_y}, pose.pan_deg, pose.tilt_deg);
  const auto rt = mapper_.to_belt_mm({right, mid_y}, pose.pan_deg, pose.tilt_deg);
  const auto t = mapper_.to_belt_mm({mid_x, top}, pose.pan_deg, pose.tilt_deg);
  const auto bt = mapper_.to_belt_mm({mid_x, bottom}, pose.pan_deg, pose.tilt_deg);
  if (!l || !rt || !t || !bt) return std::nullopt;
  return tracking::Observation{(l->x_mm + rt->x_mm) / 2.0, (t->y_mm + bt->y_mm) / 2.0, std::abs(rt->x_mm - l->x_mm),
                               std::abs(bt->y_mm - t->y_mm), true};
}

// The blobs that may be parts: fragments too small to be part of one dropped, the rest joined by
// the recipe's footprint, and what is still smaller than a part dropped.
std::vector<vision::Blob> CellLoop::part_blobs(const std::vector<vision::Blob>& blobs) const {
  const double min_area = config_.min_part_area_fraction * expected_part_area_px();
  const double min_fragment_area = config_.min_fragment_area_fraction * expected_part_area_px();
  std::vector<vision::Blob> kept;
  for (const auto& b : blobs) {
    if (b.area_px >= min_fragment_area) kept.push_back(b);
  }
  vision::join_fragments(kept, footprint_of(inspector_.recipe(), config_.frame.px_per_mm));
  std::erase_if(kept, [&](const vision::Blob& b) { return b.area_px < min_area; });
  return kept;
}

// A grab that gave no frame. An incomplete frame is counted and dropped; the camera is in fault
// once it is lost, or once no complete frame has come for the watchdog's time, whatever the grabs
// said meanwhile (silence, incomplete frames, a reconnection under way).
void CellLoop::note_camera_failure(const plc_io::IoStatus& grabbed, plc_io::TimeNs returned_at) {
  if (!last_frame_at_) last_frame_at_ = returned_at;  // no frame yet: the silence counts from the first grab
  ++failed_since_frame_;
  if (camera::is_corrupt_frame(grabbed)) {
    {
      std::lock_guard lock(mutex_);
      ++counters_.frames_corrupt;
    }
    if (corrupt_since_frame_++ == 0) plc_io::logger("camera")->warn("camera '{}': {} (not inspected)", camera_name_, grabbed.message);
  }
  const plc_io::TimeNs silent = returned_at - *last_frame_at_;
  if (grabbed.code == plc_io::IoCode::unavailable) {
    enter_camera_fault(grabbed.message);
  } else if (silent_too_long(silent)) {
    enter_camera_fault(fmt::format("no complete frame for {:.0f} ms (watchdog {:.0f} ms; last grab: {})",
                                   plc_io::ms_from_ns(silent), plc_io::ms_from_ns(silence_bound()), grabbed.message));
  }
}

void CellLoop::enter_camera_fault(const std::string& why) {
  bool started = false, again = false;
  {
    std::lock_guard lock(mutex_);
    started = !faults_.camera;
    if (started) ++counters_.camera_faults;
    faults_.camera = true;
    again = camera_safe_until_mm_.has_value();  // it stopped again during the hold: the hold restarts
    camera_safe_until_mm_.reset();
  }
  if (started)
    plc_io::logger("camera")->error("camera '{}': {}: safe state (every part rejected as not inspected) until "
                                    "frames flow again", camera_name_, why);
  else if (again)
    plc_io::logger("camera")->error("camera '{}': {}: stopped again during its hold", camera_name_, why);
}

// A complete frame, placed on the belt. After a camera fault the cell stays in its safe state
// until the belt has moved the hold, so every part that was in view while no frame came is
// rejected.
void CellLoop::note_frame_flowing(const camera::Frame& frame, double travel_mm) {
  const std::optional<plc_io::TimeNs> previous = std::exchange(last_frame_at_, frame.exposure);
  const plc_io::TimeNs silent = previous ? frame.exposure - *previous : 0;
  // Frames that never came with no failed grab to say so (the grab waited through them) are a
  // silence all the same. Not when frames are missing between the two (dropped by the queue, or
  // gaps in the camera's sequence): the camera sent them, and check_timing() judges the loss.
  // (A failed grab may have taken a sequence number: a camera that skips its silent frames.)
  const bool consecutive = !last_frame_sequence_ || frame.sequence <= *last_frame_sequence_ + 1 + failed_since_frame_;
  failed_since_frame_ = 0;
  if (consecutive && silent_too_long(silent))
    enter_camera_fault(fmt::format("no frame for {:.0f} ms before frame {} (watchdog {:.0f} ms)",
                                   plc_io::ms_from_ns(silent), frame.sequence, plc_io::ms_from_ns(silence_bound())));
  enum class Step { none, flowing, cleared } step = Step::none;
  {
    std::lock_guard lock(mutex_);
    if (!faults_.camera) return;
    if (!camera_safe_until_mm_) {
      camera_safe_until_mm_ = travel_mm + hold_mm();
      step = Step::flowing;
    } else if (travel_mm >= *camera_safe_until_mm_) {
      faults_.camera = false;
      camera_safe_until_mm_.reset();
      step = Step::cleared;
    }
  }
  if (step == Step::flowing)
    plc_io::logger("camera")->warn("camera '{}': frames flow again (frame {}, {:.0f} ms after the last complete one); "
                                   "safe state for the next {:.0f} mm of belt", camera_name_, frame.sequence,
                                   plc_io::ms_from_ns(silent), hold_mm());
  if (step == Step::cleared)
    plc_io::logger("camera")->info("camera '{}': fault cleared: frames flowed for the hold", camera_name_);
}

// The belt's answer for instant `t`. A failure is the belt fault: the safe state while it lasts
// (the cycle, or the frame, has no travel to work with), counted per failed read, logged when it
// starts and when the belt answers again.
bool CellLoop::belt_answered(const plc_io::IoStatus& st, plc_io::TimeNs t) {
  bool started = false, cleared = false;
  {
    std::lock_guard lock(mutex_);
    if (!st.ok()) {
      ++counters_.belt_faults;
      started = !faults_.belt;
    } else {
      cleared = faults_.belt;
    }
    faults_.belt = !st.ok();
  }
  if (started)
    plc_io::logger("belt")->error("belt '{}': no position for t = {:.3f} s ({}): safe state (every part rejected as "
                                  "not inspected) while it lasts", dev_.belt.name(), plc_io::s_from_ns(t), st.message);
  if (cleared) plc_io::logger("belt")->info("belt '{}': answers again", dev_.belt.name());
  return st.ok();
}

double CellLoop::belt_speed_mm_s() const {
  std::lock_guard lock(mutex_);
  return belt_speed_mm_s_;
}

std::optional<CellLoop::PlacedFrame> CellLoop::last_placed_frame() const {
  std::lock_guard lock(mutex_);
  return last_placed_;
}

void CellLoop::process(const camera::Frame& frame, const plc_io::BeltSample& belt, double started_ms) {
  {
    std::lock_guard lock(mutex_);
    ++counters_.frames;
  }
  for (LoopObserver* o : observers_) o->on_frame(frame);
  const std::vector<vision::Blob> kept = part_blobs(detector_.detect(frame.image));
  const auto& recipe = inspector_.recipe();
  const vision::PartFootprint footprint = footprint_of(recipe, config_.frame.px_per_mm);
  std::vector<tracking::Observation> obs;
  for (const vision::Blob& b : kept)
    obs.push_back(observe(b, mapper_, frame.image.size(), recipe.size_x_mm * config_.frame.px_per_mm,
                          recipe.size_y_mm * config_.frame.px_per_mm));
  const auto ids = tracker_.update(obs, belt.travel_mm);
  const double shortest_px = (recipe.size_x_mm - recipe.size_tolerance_mm) * config_.frame.px_per_mm;
  std::optional<FrameView> view;
  if (want_view_) view.emplace(FrameView{frame, belt.travel_mm, {}});
  for (std::size_t i = 0; i < ids.size(); ++i) {
    Pending& p = parts_[ids[i]];
    p.last_seen = frame.exposure;
    p.last_seen_travel_mm = belt.travel_mm;
    if (view) view->parts.push_back({ids[i], kept[i].box_px, p.judged, false, p.sequence, p.verdict, p.score, {}});
    if (p.judged) continue;
    const EdgeReach reach = reach_of(kept, i, footprint, shortest_px);
    if (obs[i].x_mm < config_.inspect_from_x_mm || !inspectable(kept[i].box_px, frame.image.size())) {
      note_leading_edge(p, frame.image, kept[i].box_px, reach, belt.travel_mm);
      continue;
    }
    const Inspection in = inspector_.inspect(frame.image, kept[i].box_px, reach);
    if (!inspector_.wholly_in_view(in, frame.image.size())) {
      note_leading_edge(p, frame.image, kept[i].box_px, reach, belt.travel_mm);
      continue;
    }
    PartEvent e;
    e.part_id = ids[i];
    e.capture_time = frame.exposure;
    e.travel_at_capture_mm = belt.travel_mm;
    const auto centre = in.located
                            ? mapper_.to_belt_mm(in.center_px)
                            : calibration::BeltPointMm{obs[i].x_mm, obs[i].y_mm};
    e.x_mm = centre.x_mm;
    e.y_mm = centre.y_mm;
    e.belt_u_mm = centre.x_mm - belt.travel_mm;
    // The leading edge: the inspection's aim (the centre of the part's last pixel downstream), or,
    // when it has none, the end of the part's silhouette box.
    const cv::Rect& box = kept[i].box_px;
    const double lead_px = in.lead_x_px.value_or(box.x + box.width - 1.0);
    const double centre_y_px = in.located ? in.center_px.y : box.y + (box.height - 1) / 2.0;
    e.lead_u_mm = leading_edge_u_mm(lead_px, centre_y_px, belt.travel_mm);
    e.verdict = in.verdict;
    e.score = in.score;
    e.angle_deg = in.angle_deg;
    e.size_along_mm = in.size_along_mm;
    e.size_across_mm = in.size_across_mm;
    e.defect_count = static_cast<int>(in.defects.size());
    for (const auto& d : in.defects) e.defect_area_mm2 += d.area_mm2;
    e.processing_ms = wall_ms() - started_ms;
    p.judged = true;
    e = give_verdict(e, &frame, &in);
    p.sequence = e.sequence;
    p.verdict = e.verdict;
    p.score = e.score;
    if (view) {
      PartOverlay& o = view->parts.back();
      o.judged = o.judged_now = true;
      o.sequence = e.sequence;
      o.verdict = e.verdict;
      o.score = e.score;
      for (const auto& d : in.defects) o.defects_px.push_back(d.box_px);
    }
  }
  if (view)
    for (LoopObserver* o : observers_) o->on_view(*view);
  // A part that will have left the view by the next frame is seen no more: it is judged now, not a
  // frame later, when frames far apart for the belt's speed may have carried it past the arm.
  judge_departed(belt.travel_mm + std::max(0.0, belt.speed_mm_s) * plc_io::s_from_ns(frame_period_));
}

// A part not judged yet may leave unjudged: where it ends is measured on every view until it is
// judged, so its reject is aimed at its edge rather than at its centre plus half the recipe's
// length (a turned or oversized part is longer than that; a centre from cut-short views is coarse).
void CellLoop::note_leading_edge(Pending& p, const cv::Mat& image, const cv::Rect& box, const EdgeReach& reach,
                                 double travel_mm) const {
  const auto lead_px = inspector_.leading_edge_px(image, box, reach);
  if (!lead_px) return;
  const double lead_u = leading_edge_u_mm(*lead_px, box.y + (box.height - 1) / 2.0, travel_mm);
  // The mean of every view: like the track's centre, each view refines where the edge sits on the belt.
  const double n = static_cast<double>(p.lead_views++);
  p.lead_u_mm = (p.lead_u_mm.value_or(0.0) * n + lead_u) / (n + 1.0);
}

double CellLoop::leading_edge_u_mm(double last_pixel_x_px, double y_px, double travel_mm) const {
  // A part's last pixel is the last one it covers at least half of: on average its edge lies half a
  // pixel past that pixel's centre (at 3 px/mm, 0.17 mm the arm would otherwise strike late).
  return mapper_.to_belt_mm({last_pixel_x_px + 0.5, y_px}).x_mm - travel_mm;
}

void CellLoop::judge_departed(double travel_mm) {
  for (const tracking::Track& t : tracker_.take_departed(travel_mm)) {
    auto it = parts_.find(t.id);
    const bool judged = it != parts_.end() && it->second.judged;
    const Pending seen = it != parts_.end() ? it->second : Pending{};
    if (it != parts_.end()) parts_.erase(it);
    if (judged) continue;
    if (seen.head_away) {
      std::lock_guard lock(mutex_);
      ++counters_.unjudged_while_away;
    }
    if (t.views < config_.min_views) {
      if (!long_enough_for_a_part(t)) {
        std::lock_guard lock(mutex_);
        ++counters_.spurious_tracks;
        continue;
      }
      // Seen too few times to judge, yet as long as a part: it is one that crossed nearly unseen.
      // It is rejected like any part that leaves unjudged, and the cell holds its safe state.
      {
        std::lock_guard lock(mutex_);
        ++counters_.parts_lost;
      }
      enter_timing_fault(&LoopFaults::part_lost, seen.last_seen_travel_mm,
                         fmt::format("part lost: track {} ({:.1f} mm long) left seen {} time(s), fewer than the {} "
                                     "needed to judge it; rejected as not inspected",
                                     t.id, t.length_mm, t.views, config_.min_views));
    }
    // Nothing leaves the cell unjudged.
    PartEvent e;
    e.part_id = t.id;
    // Where and when it was last seen: the verdict's "capture".
    e.capture_time = seen.last_seen;
    e.travel_at_capture_mm = seen.last_seen_travel_mm;
    e.belt_u_mm = t.u_mm;
    e.x_mm = t.x_at(seen.last_seen_travel_mm);
    e.y_mm = t.y_mm;
    e.lead_u_mm = seen.lead_u_mm.value_or(t.u_mm + inspector_.recipe().size_x_mm / 2.0);
    e.verdict = {false, Reason::not_inspected};
    give_verdict(e);
  }
}

// A track seen too few times is noise unless it is as long along the belt as the shortest part the
// recipe allows (its template's width when the recipe gives no size).
bool CellLoop::long_enough_for_a_part(const tracking::Track& t) const {
  const auto& r = inspector_.recipe();
  const double shortest_mm = r.size_x_mm > 0 ? r.size_x_mm - r.size_tolerance_mm
                                             : r.template_image.cols / config_.frame.px_per_mm;
  return shortest_mm > 0 && t.length_mm >= shortest_mm;
}

// Where the belt is now, and the earliest travel a pulse sent now can strike at (the arm's latency
// at the belt's speed later): a reject whose strike point is short of it is too late. Without a
// reading, the frame's own travel stands in.
double CellLoop::earliest_strike_travel_mm(double fallback_travel_mm) const {
  plc_io::BeltSample now{};
  if (!dev_.belt.read(dev_.clock.now(), now).ok()) return fallback_travel_mm;
  return plc_io::reach_mm(now, plc_io::ns_from_ms(config_.reject.latency_ms));
}

PartEvent CellLoop::give_verdict(PartEvent e, const camera::Frame* frame, const Inspection* inspection) {
  {
    std::lock_guard lock(mutex_);
    if (safe_now() && e.verdict.accept) {
      e.verdict = {false, Reason::not_inspected};
      ++counters_.safe_state_rejects;
    }
  }
  const std::optional<double> strike_travel =
      e.verdict.accept ? std::nullopt
                       : scheduler_.strike_travel_mm(e.lead_u_mm, earliest_strike_travel_mm(e.travel_at_capture_mm));
  e.reject_scheduled = strike_travel.has_value();
  {
    std::lock_guard lock(mutex_);
    e.sequence = next_sequence_++;
    timing_.verdict_lag.add(plc_io::ms_from_ns(dev_.clock.now() - e.capture_time));
    ++counters_.parts;
    if (e.verdict.accept) {
      ++counters_.accepted;
    } else {
      ++counters_.rejected;
      ++counters_.rejected_by_reason[static_cast<std::size_t>(e.verdict.reason)];
      if (!e.reject_scheduled) ++counters_.rejects_too_late;
    }
  }
  if (!e.verdict.accept && !e.reject_scheduled)
    enter_timing_fault(&LoopFaults::reject_late, e.travel_at_capture_mm,
                       fmt::format("reject too late: part {} judged after its strike point had passed the arm", e.part_id));
  // Held in belt travel, fired early by the arm's latency at the belt's speed when it gets there.
  if (strike_travel)
    actuator_.schedule_at_travel(*strike_travel, static_cast<std::uint32_t>(e.part_id),
                                 plc_io::ns_from_ms(config_.reject.latency_ms));
  for (LoopObserver* o : observers_) o->on_verdict(e, frame, inspection);
  if (sink_) sink_(e);
  return e;
}

void CellLoop::add_observer(LoopObserver* observer) {
  observers_.push_back(observer);
  want_view_ = want_view_ || observer->wants_view();
}

std::vector<float> CellLoop::fire_lateness_since(std::size_t& from) const {
  std::lock_guard lock(mutex_);
  const std::vector<float>& all = timing_.fire_lateness.samples_ms;
  std::vector<float> out(all.begin() + static_cast<std::ptrdiff_t>(std::min(from, all.size())), all.end());
  from = all.size();
  return out;
}

// What the actuation fired since the last call: counted, and each expects its confirmation.
void CellLoop::collect_fired() {
  const auto fired = actuator_.take_fired();
  const std::uint64_t inhibited = actuator_.inhibited();
  std::optional<std::string> late;
  double travel_mm = 0.0;
  {
    std::lock_guard lock(mutex_);
    counters_.rejects_inhibited += inhibited - inhibited_seen_;
    inhibited_seen_ = inhibited;
    travel_mm = last_travel_mm_;
    for (const plc_io::FiredPulse& f : fired) {
      if (!f.status.ok()) {
        ++counters_.reject_output_faults;
        faults_.reject_output = true;
        continue;
      }
      ++counters_.rejects_fired;
      const double lateness_ms = plc_io::ms_from_ns(f.lateness());
      counters_.max_fire_lateness_ms = std::max(counters_.max_fire_lateness_ms, lateness_ms);
      timing_.fire_lateness.add(lateness_ms);
      // The belt moved on while the pulse was late. A strike's error is that plus the aim's own
      // (the edge measured from the views): the aim has its measured worst (aim_budget_mm) and the
      // pulse the rest of the tolerance. So a pulse later than that is a fault: a strike can leave
      // the tolerance unseen only if the aim's error exceeds its budget, which the cell cannot know
      // on a real line (the budget is measured against truth, `cell run --truth`).
      const double off_mm = std::max(0.0, belt_speed_mm_s_) * lateness_ms * 1e-3;
      const double timing_budget_mm = config_.strike_tolerance_mm - config_.aim_budget_mm;
      if (off_mm > timing_budget_mm) {
        ++counters_.pulses_late;
        late = fmt::format("reject late: the pulse for part {} went out {:.2f} ms after its instant, {:.2f} mm of belt "
                           "(the strike tolerance less the aim's budget: {:.2f} mm)", f.part_id, lateness_ms, off_mm, timing_budget_mm);
      }
      if (confirm_) confirm_->expect(f.part_id, f.fired);
    }
  }
  if (late) enter_timing_fault(&LoopFaults::reject_late, travel_mm, *late);
  for (LoopObserver* o : observers_)
    for (const plc_io::FiredPulse& f : fired) o->on_fired(f.part_id, f.fired, f.status.ok());
}

// Matches the sensor's edges up to `now` to the pulses fired, and decides the windows that have
// closed: a missing confirmation latches the confirm fault.
void CellLoop::poll_confirmation(plc_io::TimeNs now) {
  if (dev_.confirm == nullptr) return;
  edges_.clear();
  const plc_io::IoStatus st = dev_.confirm->poll(now, edges_);  // may be I/O: not under the lock
  std::vector<plc_io::ConfirmOutcome> decided;
  {
    std::lock_guard lock(mutex_);
    if (!st.ok()) ++counters_.confirm_input_faults;
    for (const plc_io::TimeNs edge : edges_) confirm_->on_confirm(edge);
    decided = confirm_->poll(now);
    for (const plc_io::ConfirmOutcome& o : decided) {
      if (o.confirmed) {
        ++counters_.rejects_confirmed;
      } else {
        ++counters_.rejects_unconfirmed;
        faults_.reject_confirm = true;
      }
    }
  }
  for (LoopObserver* ob : observers_)
    for (const plc_io::ConfirmOutcome& o : decided)
      ob->on_confirmation(o.part_id, o.confirmed, o.confirmed ? o.confirmed_at : o.fired);
}

void CellLoop::service_actuation(plc_io::TimeNs until) {
  if (until <= serviced_until_) return;  // already done up to there (the camera's wait asks again)
  serviced_until_ = until;
  actuator_.fire_due(until);
  collect_fired();
  poll_confirmation(until);
}

void CellLoop::start_actuation() {
  if (field_running_) return;
  actuator_.start();
  field_running_ = true;
  field_thread_ = std::thread([this] { run_field_io(); });
}

void CellLoop::run_field_io() {
  for (plc_io::TimeNs next = dev_.clock.now(); field_running_; next += config_.field_poll_ns) {
    dev_.clock.sleep_until(next);
    collect_fired();
    poll_confirmation(dev_.clock.now());
  }
}

void CellLoop::stop_threads() {
  actuator_.stop();
  field_running_ = false;
  if (field_thread_.joinable()) field_thread_.join();
}

void CellLoop::finish() {
  judge_departed(std::numeric_limits<double>::infinity());
  // What is still scheduled fires when the belt gets there; a belt that never does (stopped for
  // good) leaves it pending after this bound, and it is not counted as fired.
  constexpr plc_io::TimeNs kDrainBound = plc_io::ns_from_s(60);
  const plc_io::TimeNs started = dev_.clock.now();
  const bool threaded = field_running_;
  for (plc_io::TimeNs t = started; actuator_.pending() > 0 && t - started < kDrainBound;) {
    t += threaded ? config_.field_poll_ns : std::max<plc_io::TimeNs>(frame_period_, 1);
    if (threaded) dev_.clock.sleep_until(t);
    else service_actuation(t);
  }
  // The last pulse's confirmation window closes before the run's counters are final.
  const plc_io::TimeNs settle = std::max(started, dev_.clock.now()) + config_.confirm_window_ns + plc_io::ns_from_ms(1);
  if (threaded) {
    dev_.clock.sleep_until(settle);
    stop_threads();
    collect_fired();
    poll_confirmation(dev_.clock.now());
  } else {
    service_actuation(settle);
  }
}

}  // namespace cell::line
