#pragma once
// The cell's cycle: grab -> detect -> track -> inspect -> decide -> schedule the reject, and the
// actuation that fires scheduled rejects at their belt position (plc_io::Actuator, the one
// implementation, stepped under virtual time or on its own thread in real time) and checks each
// against the reject confirmation sensor. The loop talks to devices only through their
// interfaces; the simulated line and a real line run this same code.
#include <algorithm>
#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "calibration/belt_frame.hpp"
#include "calibration/pixel_mapper.hpp"
#include "cell/line/inspector.hpp"
#include "cell/camera/camera.hpp"
#include "cell/tracking/reject_scheduler.hpp"
#include "cell/tracking/tracker.hpp"
#include "cell/vision/detector.hpp"
#include "plc_io/actuator.hpp"
#include "plc_io/belt_position.hpp"
#include "plc_io/clock.hpp"
#include "plc_io/confirm_input.hpp"
#include "plc_io/pan_tilt_head.hpp"
#include "plc_io/reject_confirm.hpp"
#include "plc_io/reject_output.hpp"

namespace cell::line {

struct LoopConfig {
  vision::DetectorParams detector;
  tracking::TrackerParams tracker;
  tracking::RejectSchedulerParams reject;
  calibration::BeltFrame frame;
  // The camera's lens (the calibration's intrinsics): image points are undistorted before they
  // are placed on the belt. Not present: the image is taken as distortion-free.
  calibration::Intrinsics lens;
  // The frame watchdog (the line file's camera.timeout_ms): no complete frame for this long (the
  // camera silent, being reopened, or sending only incomplete frames) is a camera fault, and the
  // cell is in its safe state until frames flow again and the belt has moved safe_hold_mm more.
  // A lost camera (IoCode::unavailable) is a fault at once. 0: three frame periods. Each grab
  // waits at most this, and at most one frame period, so a silence is noticed in time.
  plc_io::TimeNs frame_timeout = 0;
  // A blob smaller than this fraction of the recipe's part area is debris, not a part.
  double min_part_area_fraction = 0.25;
  // Blobs of at least this fraction that together make no more than one part (a part cut in two by
  // a band of print that matches the belt) are joined into one before that test; smaller ones
  // (specks, a rim's sliver) are left alone.
  double min_fragment_area_fraction = 0.1;
  // A track seen fewer times than this before it leaves is noise, not a part.
  int min_views = 2;
  // The trigger line: a part is inspected on its first whole view with its centre downstream of
  // this x (mm from the optical axis), nearer the axis where the view is least distorted.
  double inspect_from_x_mm = -1e9;
  // Every pulse expects one confirmation within this window (when a confirm input is present).
  plc_io::TimeNs confirm_window_ns = plc_io::ns_from_ms(plc_io::reject_defaults::confirm_window_ms);
  // Real time: how often the field-I/O thread collects fired pulses and polls the confirm input.
  plc_io::TimeNs field_poll_ns = plc_io::ns_from_ms(1);
  bool actuation_realtime_priority = true;  // SCHED_FIFO for the actuation thread, if allowed
  // Keeping up. A frame whose processing starts later than this after its exposure means the loop
  // is behind (0: three frame periods). A pulse fired so late that the belt moved more than
  // strike_tolerance_mm less aim_budget_mm (the aim's own worst error) meanwhile may have missed
  // its point. The belt may travel at most whole_view_window_mm
  // between two frames processed (the stretch past the trigger where every part is wholly in view;
  // 0: not checked): more, and a part may have crossed the zone unseen. Each of these is a timing
  // fault: the cell is in its safe state from it until the belt has moved safe_hold_mm more (0: the
  // view's length), so every part that was in view meanwhile is rejected. The camera fault holds
  // the same stretch once frames flow again.
  plc_io::TimeNs max_frame_lag_ns = 0;
  double strike_tolerance_mm = 1.0;
  double aim_budget_mm = 0.7;
  double whole_view_window_mm = 0.0;
  double safe_hold_mm = 0.0;
  // The inspection camera on a pan/tilt head (Devices::head, the seed's arrangement): a frame is
  // inspected only when the head's pose read back at its exposure is within head_home_tolerance_deg of
  // head_home on both axes. A frame taken away from home is not inspected and the detector's belt
  // model does not learn from it; with the head's pose read at its exposure and head_geometry
  // present, its parts are detected against the belt's level and placed through the pose, and
  // confirm the tracks (tracking::View::away). Without a pose it shows nothing.
  plc_io::PanTiltPose head_home;
  calibration::HeadGeometry head_geometry;  // the head's geometry (calibration/head_geometry.hpp)
  double head_home_tolerance_deg = 0.1;
  // The belt may travel at most this between two frames at home (the stretch where a part is
  // wholly in view; 0: not checked). More, and a part may have crossed the zone while the head was
  // away, never seen: the frames-lost timing fault (safe state, the PLC told), since the cell
  // cannot reject a part it never saw.
  double head_away_window_mm = 0.0;
};

// Samples of one timing figure (ms), summarised by percentiles. Kept apart from the counters,
// which are copied every cycle.
struct Distribution {
  std::vector<float> samples_ms;
  void add(double ms) { samples_ms.push_back(static_cast<float>(ms)); }
  Distribution& operator+=(const Distribution& o) {
    samples_ms.insert(samples_ms.end(), o.samples_ms.begin(), o.samples_ms.end());
    return *this;
  }
  std::size_t count() const { return samples_ms.size(); }
  double percentile(double p) const;  // 0 when empty; p in [0, 100]
  double max() const { return percentile(100.0); }
};

// How far behind the belt the loop worked: exposure to the start of processing (every frame),
// exposure to the verdict (every part), a pulse's call after its due instant (every pulse); and
// how long each frame's processing took on the wall clock (detect, track, inspect, decide).
struct LoopTiming {
  Distribution frame_lag;
  Distribution verdict_lag;
  Distribution fire_lateness;
  Distribution processing;
  LoopTiming& operator+=(const LoopTiming& o) {
    frame_lag += o.frame_lag;
    verdict_lag += o.verdict_lag;
    fire_lateness += o.fire_lateness;
    processing += o.processing;
    return *this;
  }
};

struct PartEvent {
  std::uint64_t sequence = 0;       // 1, 2, ... in the order verdicts are given
  std::uint64_t part_id = 0;        // the tracker's id
  plc_io::TimeNs capture_time = 0;  // exposure of the frame the verdict came from
  double travel_at_capture_mm = 0.0;
  double x_mm = 0.0;                // centre at capture, from the optical axis
  double y_mm = 0.0;
  double belt_u_mm = 0.0;           // belt-fixed coordinate of the centre
  double lead_u_mm = 0.0;           // belt-fixed coordinate of the leading (downstream) edge
  Verdict verdict;
  double score = 0.0;
  double angle_deg = 0.0;
  double size_along_mm = 0.0;
  double size_across_mm = 0.0;
  int defect_count = 0;
  double defect_area_mm2 = 0.0;
  double processing_ms = 0.0;       // detect-to-verdict for this part's frame (wall time)
  bool reject_scheduled = false;
};

struct Counters {
  std::uint64_t frames = 0;
  std::uint64_t camera_faults = 0;   // times the cell entered its safe state for want of frames
  std::uint64_t frames_corrupt = 0;  // incomplete or corrupt frames dropped, never inspected
  std::uint64_t belt_faults = 0;     // belt reads that failed (the frame or the cycle had no travel)
  std::uint64_t parts = 0;  // verdicts given
  std::uint64_t accepted = 0;
  std::uint64_t rejected = 0;
  std::array<std::uint64_t, kReasonCount> rejected_by_reason{};
  std::uint64_t rejects_fired = 0;
  std::uint64_t rejects_confirmed = 0;    // the confirmation sensor saw it within the window
  std::uint64_t rejects_unconfirmed = 0;  // no confirmation within the window (confirm fault)
  std::uint64_t reject_output_faults = 0; // pulses the output refused (e.g. remote I/O link down)
  std::uint64_t confirm_input_faults = 0; // confirm input reads that failed
  std::uint64_t rejects_too_late = 0;  // the strike point had passed when the verdict came
  std::uint64_t rejects_inhibited = 0; // due while the PLC inhibited rejects
  std::uint64_t safe_state_rejects = 0; // parts rejected because the cell was in its safe state
  std::uint64_t recipe_switches = 0;
  std::uint64_t spurious_tracks = 0;   // seen too few times to be a part, and too short for one
  std::uint64_t parts_lost = 0;        // seen too few times to judge, but long enough to be a part
  std::uint64_t record_faults = 0;     // verdicts the records could not take (disk full, busy, fsync)
  std::uint64_t frames_dropped = 0;    // never processed: gaps in the camera's sequence, queue overflows
  std::uint64_t frames_late = 0;       // processed later than max_frame_lag after their exposure
  std::uint64_t pulses_late = 0;       // fired so late that the belt moved strike_tolerance_mm - aim_budget_mm
  std::uint64_t timing_faults = 0;     // times the cell entered its safe state for a timing fault
  std::uint64_t frames_away = 0;       // not inspected: the inspection camera's head was away from home
  std::uint64_t unjudged_while_away = 0;  // left unjudged (rejected, not inspected) after the head was away
  std::uint64_t parts_seen_away = 0;   // tracked parts seen in a frame taken away (each counted once)
  double max_fire_lateness_ms = 0.0;

  // Two runs' counters as one (a run of several products is one cell): counts add, the worst
  // lateness is the worse of the two.
  Counters& operator+=(const Counters& o) {
    frames += o.frames;
    camera_faults += o.camera_faults;
    frames_corrupt += o.frames_corrupt;
    belt_faults += o.belt_faults;
    parts += o.parts;
    accepted += o.accepted;
    rejected += o.rejected;
    for (std::size_t i = 0; i < kReasonCount; ++i) rejected_by_reason[i] += o.rejected_by_reason[i];
    rejects_fired += o.rejects_fired;
    rejects_confirmed += o.rejects_confirmed;
    rejects_unconfirmed += o.rejects_unconfirmed;
    reject_output_faults += o.reject_output_faults;
    confirm_input_faults += o.confirm_input_faults;
    rejects_too_late += o.rejects_too_late;
    rejects_inhibited += o.rejects_inhibited;
    safe_state_rejects += o.safe_state_rejects;
    recipe_switches += o.recipe_switches;
    spurious_tracks += o.spurious_tracks;
    parts_lost += o.parts_lost;
    record_faults += o.record_faults;
    frames_dropped += o.frames_dropped;
    frames_late += o.frames_late;
    pulses_late += o.pulses_late;
    timing_faults += o.timing_faults;
    frames_away += o.frames_away;
    unjudged_while_away += o.unjudged_while_away;
    parts_seen_away += o.parts_seen_away;
    max_fire_lateness_ms = std::max(max_fire_lateness_ms, o.max_fire_lateness_ms);
    return *this;
  }
};

// What one processed frame showed, for a live view (the web HMI): each tracked part's box, and its
// verdict once it has one. The frame is lent for the call only: an observer that keeps it copies it.
struct PartOverlay {
  std::uint64_t part_id = 0;
  cv::Rect box_px;
  bool judged = false;
  bool judged_now = false;          // judged on this frame (its defects below are this frame's)
  std::uint64_t sequence = 0;       // the verdict's PartEvent::sequence, when judged
  Verdict verdict;
  double score = 0.0;
  std::vector<cv::Rect> defects_px; // when judged_now
};
struct FrameView {
  const camera::Frame& frame;
  double travel_mm = 0.0;
  std::vector<PartOverlay> parts;
};

struct Devices {
  camera::Camera& camera;
  plc_io::BeltPosition& belt;
  plc_io::RejectOutput& reject;
  plc_io::Clock& clock;
  plc_io::ConfirmInput* confirm = nullptr;  // none: pulses are not confirmed
  plc_io::PanTiltHead* head = nullptr;      // the head the inspection camera is on; none: a fixed camera
};

// The loop's faults. The field-I/O ones and the record fault latch until they are cleared (the
// PLC's clear-fault bit, clear_faults()); the timing ones and a lost part last while the cell is in
// their safe state, and clear by themselves once it has kept up for the hold. The input ones
// (camera, belt) last while their device fails and clear by themselves: the belt's at its next
// good read, the camera's once frames flow again and the belt has moved the hold. All but the
// field-I/O ones put the cell in its safe state (every part rejected).
struct LoopFaults {
  bool camera = false;          // no complete frame for frame_timeout, or the camera lost
  bool belt = false;            // the belt position could not be read
  bool reject_confirm = false;  // a pulse was not confirmed within the window
  bool reject_output = false;   // the reject output refused a pulse
  bool loop_behind = false;     // frames processed later than the bound after their exposure
  bool frames_lost = false;     // frames missing where a part could have crossed the zone unseen
  bool reject_late = false;     // a verdict after its strike point, or a pulse fired too late
  bool part_lost = false;       // a track long enough to be a part left seen too few times to judge
  bool record = false;          // a verdict could not be recorded (latched)
  bool timing() const { return loop_behind || frames_lost || reject_late; }
  bool inputs() const { return camera || belt; }
  bool held() const { return timing() || part_lost; }  // clear by themselves after the safe hold
  bool safe() const { return held() || record || inputs(); }  // the cell is in its safe state
  bool any() const { return reject_confirm || reject_output || safe(); }
};

// The loop's one observer interface: what the records and the live view need beside the verdict
// (the event sink has it): the frames, each judged part's inspection, each frame's tracked parts
// with their boxes and verdicts, and when each reject fired and whether it was confirmed. Called
// on the thread that does it (the frame thread; fired and confirmed from the field-I/O thread in
// real time), never under the loop's lock; it must hand over and return, never wait. Each call
// does nothing unless overridden: an observer takes what it needs.
class LoopObserver {
 public:
  virtual ~LoopObserver() = default;
  virtual void on_frame(const camera::Frame& /*frame*/) {}  // every frame processed, before its parts
  // Just before the sink hears of the same verdict, on the same thread. `frame` and `inspection`
  // are null for a part judged without one (it left the view unjudged).
  virtual void on_verdict(const PartEvent& /*e*/, const camera::Frame* /*frame*/, const Inspection* /*inspection*/) {}
  // Every frame processed, after its parts: the view (built only when an observer wants it).
  virtual bool wants_view() const { return false; }
  virtual void on_view(const FrameView& /*view*/) {}
  virtual void on_fired(std::uint64_t /*part_id*/, plc_io::TimeNs /*fired*/, bool /*output_took_it*/) {}
  virtual void on_confirmation(std::uint64_t /*part_id*/, bool /*confirmed*/, plc_io::TimeNs /*at*/) {}
};

class CellLoop {
 public:
  using EventSink = std::function<void(const PartEvent&)>;

  CellLoop(Devices devices, Inspector inspector, LoopConfig config, EventSink sink);
  ~CellLoop();
  // Added before the loop runs, heard in the order added. Each must outlive the loop.
  void add_observer(LoopObserver* observer);

  // One cycle on one thread: acquire, handle, then fire the rejects due before the next frame.
  // Returns false when the camera reports the end of its stream. (Virtual time.)
  bool cycle();
  // The same steps for separate threads (real time): start_actuation() starts the actuation
  // thread (fires at absolute times) and the field-I/O thread (confirmations); acquisition calls
  // acquire() and hands the result, with the instant the grab returned, to the processing thread,
  // which calls handle(). A failed grab is judged at that instant, not when it is processed: a
  // processing thread running behind is no camera silence.
  void start_actuation();
  plc_io::IoStatus acquire(camera::Frame& frame, plc_io::TimeNs& returned_at);
  void handle(const plc_io::IoStatus& grabbed, const camera::Frame& frame, plc_io::TimeNs returned_at);
  // Virtual time: fires every scheduled reject due by `until`, each at its instant, then
  // collects the fired pulses and the confirmations up to `until`.
  void service_actuation(plc_io::TimeNs until);
  // Judges what is still tracked (end of a run), fires what remains scheduled once the belt gets
  // there, waits out the last confirmation window, and stops the threads.
  void finish();

  Counters counters() const;
  LoopTiming timing() const;  // a copy of every sample so far: for the end of a run
  // Frames lost between acquisition and processing (the runner's queue overflowed): counted, and a
  // timing fault when a part could have crossed the zone unseen meanwhile.
  void note_frames_dropped(std::uint64_t count);
  // The belt speed the cell works with: its belt source's estimate at the last frame.
  double belt_speed_mm_s() const;
  // The last frame placed on the belt: its exposure, the belt travel then, and when the loop had
  // processed it (the clock's time: under virtual time the exposure, since processing takes none,
  // whatever the actuation stepped the clock to afterwards). None before the first. What a
  // service that acts on the belt each cycle (the pan/tilt head) works from.
  struct PlacedFrame {
    plc_io::TimeNs exposure = 0;
    double travel_mm = 0.0;
    plc_io::TimeNs processed_at = 0;
    std::uint64_t sequence = 0;  // the camera's
    // With the inspection camera on a head: the pose read back at the exposure (the head's status
    // says whether it answered) and whether the frame was inspected (the head at home). What the
    // head's follower works from, so the head is asked once a frame.
    std::optional<plc_io::IoStatus> head_read;
    plc_io::PanTiltPose head_pose;
    bool inspected = true;
    // A part tracked in this view still waits for its verdict: the head must stay home.
    bool unjudged_in_view = false;
    // Taken away from home: the tracked parts seen in it, where the pose put them (belt mm, x from
    // the optical axis at home).
    struct AwaySighting {
      std::uint64_t part_id = 0;
      double x_mm = 0.0;
      double y_mm = 0.0;
    };
    std::vector<AwaySighting> away_parts;
  };
  std::optional<PlacedFrame> last_placed_frame() const;
  std::size_t pending_rejects() const { return actuator_.pending(); }  // scheduled, not yet fired
  // Switches the recipe. Call it on the processing thread, between frames (as the PLC link does):
  // the next frame, and every part not yet judged, is judged by `next`; verdicts already given
  // stand.
  void switch_recipe(Inspector next);
  int active_recipe_number() const;
  // Zeroes the counters (the PLC's or maintenance's reset); verdicts already given stand.
  void reset_counters();
  // While inhibited, due rejects are dropped and counted, not fired (the PLC's reject inhibit).
  void set_reject_inhibit(bool inhibit);
  // The safe state (e.g. the PLC's watchdog expired: nobody hears the verdicts): every part is
  // rejected as not_inspected, so nothing passes that the line could not account for. Cleared
  // when the fault clears.
  void set_safe_state(bool safe);
  bool in_safe_state() const;
  // Latched field-I/O faults. They stay until cleared; the next failure latches again. The cell
  // keeps judging, counting and firing meanwhile: the fault tells the PLC, which stops the line.
  LoopFaults faults() const;
  void clear_faults();
  // The reject pulses' lateness samples (ms) from index `from` on, and `from` moved past them: what
  // a reader that keeps its own histogram needs, without copying every sample each time.
  std::vector<float> fire_lateness_since(std::size_t& from) const;
  // A verdict could not be recorded (the event sink's store threw): latched until clear_faults(),
  // counted, and the cell is in its safe state meanwhile. Rejects owed still fire. Logged once per
  // latch. Call it from the event sink (the processing thread).
  void latch_record_fault(const std::string& why);

 private:
  struct Pending {
    bool judged = false;
    plc_io::TimeNs last_seen = 0;   // exposure of the last frame it was seen in
    double last_seen_travel_mm = 0.0;
    // Belt-fixed coordinate of its leading edge by the caliper, the mean of the views measured
    // while it was not judged (for a part that leaves unjudged); none when no view showed its end.
    std::optional<double> lead_u_mm;
    int lead_views = 0;
    std::uint64_t sequence = 0;  // the verdict, once judged (for the frame observer)
    Verdict verdict;
    double score = 0.0;
    bool head_away = false;  // the head was away from home while it waited for its verdict
    bool seen_away = false;  // seen in a frame taken away (counted in parts_seen_away)
  };
  void process(const camera::Frame& frame, const plc_io::BeltSample& belt, double started_ms);
  // The inspection camera's head at the frame's exposure: true when the frame may be inspected.
  bool head_at_home(const camera::Frame& frame, PlacedFrame& placed);
  void pass_away_frame(const camera::Frame& frame, const plc_io::BeltSample& belt, const PlacedFrame& placed);
  void track_away(const camera::Frame& frame, const plc_io::BeltSample& belt, const plc_io::PanTiltPose& pose,
                  std::optional<FrameView>& view);
  std::optional<tracking::Observation> observe_away(const vision::Blob& b, const plc_io::PanTiltPose& pose) const;
  std::vector<vision::Blob> part_blobs(const std::vector<vision::Blob>& blobs) const;
  void check_head_absence(const camera::Frame& frame, double travel_mm, bool at_home);
  void collect_fired();
  void poll_confirmation(plc_io::TimeNs now);
  void run_field_io();
  void stop_threads();
  // Belt-fixed coordinate of the edge of a part whose last pixel downstream is centred at
  // last_pixel_x_px, in a view taken at belt travel travel_mm.
  double leading_edge_u_mm(double last_pixel_x_px, double y_px, double travel_mm) const;
  void note_leading_edge(Pending& p, const cv::Mat& image, const cv::Rect& box, const EdgeReach& reach,
                         double travel_mm) const;
  void judge_departed(double travel_mm);
  // Returns it as given (sequence set, safe state applied).
  PartEvent give_verdict(PartEvent event, const camera::Frame* frame = nullptr, const Inspection* inspection = nullptr);
  void check_timing(const camera::Frame& frame, const plc_io::BeltSample& belt);
  // The camera and belt paths: a grab that gave no frame, a frame that came, the belt read for an
  // instant (false: the belt fault, logged and counted).
  void note_camera_failure(const plc_io::IoStatus& grabbed, plc_io::TimeNs returned_at);
  void enter_camera_fault(const std::string& why);
  void note_frame_flowing(const camera::Frame& frame, double travel_mm);
  bool belt_answered(const plc_io::IoStatus& st, plc_io::TimeNs t);
  plc_io::TimeNs silence_bound() const;
  plc_io::TimeNs grab_wait() const;
  bool silent_too_long(plc_io::TimeNs silent) const;
  double hold_mm() const;
  void enter_timing_fault(bool LoopFaults::*which, double travel_mm, const std::string& why);
  bool long_enough_for_a_part(const tracking::Track& t) const;
  void update_timing_faults(double travel_mm);
  bool safe_now() const;  // caller holds mutex_
  double earliest_strike_travel_mm(double fallback_travel_mm) const;
  double expected_part_area_px() const;
  bool inspectable(const cv::Rect& blob, cv::Size image) const;

  Devices dev_;
  Inspector inspector_;
  LoopConfig config_;
  EventSink sink_;
  std::vector<LoopObserver*> observers_;  // set before the loop runs
  bool want_view_ = false;                // one of them wants each frame's view
  calibration::PixelMapper mapper_;  // image px -> belt mm (undistorted), from lens and frame
  vision::Detector detector_;
  tracking::Tracker tracker_;
  tracking::RejectScheduler scheduler_;     // where each strike is; the actuator holds and fires them
  plc_io::Actuator actuator_;
  std::optional<plc_io::RejectConfirmWatcher> confirm_;  // guarded by mutex_
  LoopFaults faults_;                                    // guarded by mutex_
  std::uint64_t inhibited_seen_ = 0;                     // guarded by mutex_
  std::vector<plc_io::TimeNs> edges_;                    // field-I/O side only
  std::thread field_thread_;
  std::atomic<bool> field_running_{false};
  std::map<std::uint64_t, Pending> parts_;  // by track id, until the track departs
  Counters counters_;                      // guarded by mutex_
  double belt_speed_mm_s_ = 0.0;           // guarded by mutex_
  mutable std::mutex mutex_;
  std::uint64_t next_sequence_ = 1;
  bool safe_state_ = false;      // guarded by mutex_ (set from outside: the PLC's watchdog)
  double timing_safe_until_mm_ = -1e300;  // guarded by mutex_: the timing faults' hold
  double last_travel_mm_ = 0.0;           // guarded by mutex_: at the last frame processed
  std::optional<PlacedFrame> last_placed_;  // guarded by mutex_
  LoopTiming timing_;                     // guarded by mutex_
  std::optional<std::uint64_t> last_frame_sequence_;  // processing thread only
  std::optional<double> last_frame_travel_mm_;        // processing thread only
  std::optional<double> last_home_travel_mm_;         // processing thread only: the last frame inspected
  double worst_lag_ms_ = 0.0;                          // processing thread only: while behind
  int active_recipe_number_ = 0;             // guarded by mutex_
  plc_io::TimeNs frame_period_ = 0;
  // The camera path (processing thread only, but for the fault and its hold, under mutex_): when
  // the last complete frame was exposed (or the first grab failed), the corrupt frames since, and
  // the travel at which the camera fault's hold ends once frames flow again.
  std::optional<plc_io::TimeNs> last_frame_at_;
  std::uint64_t corrupt_since_frame_ = 0;
  std::uint64_t failed_since_frame_ = 0;  // grabs that gave no frame since the last complete one
  std::optional<double> camera_safe_until_mm_;  // guarded by mutex_
  // Virtual time: the actuation has fired what was due up to here (cycle()'s grab waits no longer).
  plc_io::TimeNs serviced_until_ = std::numeric_limits<plc_io::TimeNs>::min();
  std::string camera_name_;
};

}  // namespace cell::line
