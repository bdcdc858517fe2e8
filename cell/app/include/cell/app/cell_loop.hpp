#pragma once
// The cell's cycle: grab -> detect -> track -> inspect -> decide -> schedule the reject, and the
// actuation that fires scheduled rejects at their belt position. The loop talks to devices only
// through their interfaces; the simulated line and a real line run this same code.
#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <vector>

#include "calibration/belt_frame.hpp"
#include "calibration/pixel_mapper.hpp"
#include "cell/app/inspector.hpp"
#include "cell/camera/camera.hpp"
#include "cell/tracking/reject_scheduler.hpp"
#include "cell/tracking/tracker.hpp"
#include "cell/vision/detector.hpp"
#include "plc_io/belt_position.hpp"
#include "plc_io/clock.hpp"
#include "plc_io/reject_output.hpp"

namespace cell::app {

struct LoopConfig {
  vision::DetectorParams detector;
  tracking::TrackerParams tracker;
  tracking::RejectSchedulerParams reject;
  calibration::BeltFrame frame;
  // The camera's lens (the calibration's intrinsics): image points are undistorted before they
  // are placed on the belt. Not present: the image is taken as distortion-free.
  calibration::Intrinsics lens;
  plc_io::TimeNs frame_timeout = plc_io::ns_from_ms(500);
  // A blob smaller than this fraction of the recipe's part area is debris, not a part.
  double min_part_area_fraction = 0.25;
  // A track seen fewer times than this before it leaves is noise, not a part.
  int min_views = 2;
  // The trigger line: a part is inspected on its first whole view with its centre downstream of
  // this x (mm from the optical axis), nearer the axis where the view is least distorted.
  double inspect_from_x_mm = -1e9;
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
  std::uint64_t camera_faults = 0;
  std::uint64_t parts = 0;  // verdicts given
  std::uint64_t accepted = 0;
  std::uint64_t rejected = 0;
  std::array<std::uint64_t, kReasonCount> rejected_by_reason{};
  std::uint64_t rejects_fired = 0;
  std::uint64_t rejects_too_late = 0;  // the strike point had passed when the verdict came
  std::uint64_t rejects_inhibited = 0; // due while the PLC inhibited rejects
  std::uint64_t safe_state_rejects = 0; // parts rejected because the cell was in its safe state
  std::uint64_t recipe_switches = 0;
  std::uint64_t spurious_tracks = 0;   // seen too few times to be a part
  double max_fire_lateness_ms = 0.0;
};

struct Devices {
  camera::Camera& camera;
  plc_io::BeltPosition& belt;
  plc_io::RejectOutput& reject;
  plc_io::Clock& clock;
};

class CellLoop {
 public:
  using EventSink = std::function<void(const PartEvent&)>;

  CellLoop(Devices devices, Inspector inspector, LoopConfig config, EventSink sink);

  // One cycle on one thread: acquire, handle, then fire the rejects due before the next frame.
  // Returns false when the camera reports the end of its stream. (Virtual time.)
  bool cycle();
  // The same steps for separate threads (real time): acquisition calls acquire() and hands the
  // result to the processing thread, which calls handle(); the actuation thread calls
  // service_actuation().
  plc_io::IoStatus acquire(camera::Frame& frame);
  void handle(const plc_io::IoStatus& grabbed, const camera::Frame& frame);
  // Fires every scheduled reject whose command time is at or before `until`, each at its time
  // (absolute sleeps on the clock). Called between frames under virtual time, or by the
  // actuation thread in real time.
  void service_actuation(plc_io::TimeNs until);
  // Judges what is still tracked (end of a run) and fires what remains scheduled.
  void finish();

  Counters counters() const;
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

 private:
  struct Pending {
    bool judged = false;
  };
  void process(const camera::Frame& frame, const plc_io::BeltSample& belt, double started_ms);
  void judge_departed(double travel_mm);
  void give_verdict(PartEvent event);
  double expected_part_area_px() const;
  bool inspectable(const cv::Rect& blob, cv::Size image) const;

  Devices dev_;
  Inspector inspector_;
  LoopConfig config_;
  EventSink sink_;
  calibration::PixelMapper mapper_;  // image px -> belt mm (undistorted), from lens and frame
  vision::Detector detector_;
  tracking::Tracker tracker_;
  tracking::RejectScheduler scheduler_;  // guarded by mutex_
  std::map<std::uint64_t, Pending> parts_;  // by track id, until the track departs
  Counters counters_;                      // guarded by mutex_
  mutable std::mutex mutex_;
  std::uint64_t next_sequence_ = 1;
  bool reject_inhibit_ = false;  // guarded by mutex_
  bool safe_state_ = false;      // guarded by mutex_
  int active_recipe_number_ = 0;             // guarded by mutex_
  plc_io::TimeNs frame_period_ = 0;
};

}  // namespace cell::app
