#pragma once
// The hand-off between the frame loop and everyone who watches it (the web HMI, /metrics, MQTT's
// counters): the processing thread publishes a snapshot (the latest frame with its parts, the
// counters as the PLC sees them, the active faults, the recipe, timing histograms), and readers on
// other threads take the latest one. The loop never waits for a reader: it swaps a pointer under a
// mutex held for that swap alone, and copies a frame only as often as the feed is asked to.
#include <chrono>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "cell/line/cell_loop.hpp"
#include "cell/services/cell_faults.hpp"
#include "cell/services/plc_link.hpp"

namespace cell::services {

// Fixed buckets (upper bounds, ascending; +Inf implied). Prometheus's cumulative form is derived
// when written.
struct Histogram {
  std::vector<double> upper_bounds;
  std::vector<std::uint64_t> counts;  // per bucket, not cumulative; one more than the bounds
  double sum = 0.0;
  std::uint64_t count = 0;
  explicit Histogram(std::vector<double> bounds = {});
  void add(double v);
};

// One active fault as the operator's banner shows it.
struct FaultNotice {
  std::string code;        // stable name (reject_confirm, plc_watchdog, camera, ...: cell_faults.hpp)
  int plc_code = 0;        // its number in the PLC's fault table (register 8)
  std::string title;       // what happened, in a few words
  std::string what_to_do;  // for the operator or maintenance
  std::int64_t since_unix_ms = 0;
};

// What the operator and the plant watch, published by the processing thread.
struct LiveStatus {
  std::uint64_t version = 0;
  std::int64_t published_unix_ms = 0;
  std::string cell;
  bool running = false;                    // judging parts (not lingering after the run)
  line::Counters counters;                 // as the PLC sees them: earlier batches + the running loop
  std::string recipe;
  int recipe_number = 0;
  bool safe_state = false;
  bool camera_ok = true;                   // frames are coming (fault code 4 not active)
  std::optional<PlcLink::LinkState> plc;   // none: no PLC link configured
  double belt_speed_mm_s = 0.0;
  double frame_rate_hz = 0.0;              // frames processed per second of wall time, lately
  std::vector<FaultNotice> faults;         // active ones, oldest first
  plc_io::FaultTable fault_table;          // every code as the PLC sees it: active, occurrences
  plc_io::HeadPublished head;              // the pan/tilt head as inputs 82-88 show it (none: no head)
  Histogram inspection_ms;                 // detect-to-verdict of each judged part
  Histogram reject_lateness_ms;            // each pulse's call after its due instant
};

struct LiveFrame {
  std::uint64_t number = 0;                // frames published so far
  std::uint64_t camera_sequence = 0;
  std::int64_t capture_unix_ms = 0;        // the exposure, on the wall clock (real time; else publication)
  cv::Mat image;                           // a copy, as the camera gave it
  std::vector<line::PartOverlay> parts;
};

struct LiveFeedConfig {
  std::string cell = "cell";
  std::chrono::milliseconds status_interval{100};  // at most this often a status
  std::chrono::milliseconds frame_interval{200};   // at most this often a frame copy
};

// Histogram bounds: inspection times and pulse lateness, in ms.
std::vector<double> inspection_buckets_ms();
std::vector<double> lateness_buckets_ms();

// One of the loop's observers (the reject pictures are the records': records_view.hpp).
class LiveFeed final : public line::LoopObserver {
 public:
  explicit LiveFeed(LiveFeedConfig config);

  // --- the processing thread ---
  // A loop starts: `wall_clock` is its clock when it runs in real time (a frame's age is then
  // measured on it); null for virtual time, where a frame counts as captured when it is shown.
  void begin_batch(const plc_io::Clock* wall_clock) { wall_clock_ = wall_clock; }
  // The loop's observer: each verdict's inspection time, and each processed frame's view.
  void on_verdict(const line::PartEvent& e, const camera::Frame* frame, const line::Inspection* inspection) override;
  bool wants_view() const override { return true; }
  void on_view(const line::FrameView& view) override;
  // Once per cycle: publishes a status when one is due, with the counters as the PLC sees them
  // (earlier batches' and the running loop's). The faults and the head are the PLC link's as it
  // published them; with `plc` null, built from the loop and `more` the same way.
  void on_cycle(const line::CellLoop& loop, const line::Counters& counters, const std::string& recipe, int recipe_number,
                const PlcLink* plc, const FaultSources& more, bool running);
  // A batch's loop ends: the next one's timing starts afresh.
  void on_batch_end();

  // --- any thread ---
  std::shared_ptr<const LiveStatus> status() const;
  std::shared_ptr<const LiveFrame> frame() const;

 private:
  void note_faults(const plc_io::FaultTable& table, std::int64_t now_ms);

  LiveFeedConfig config_;
  // Processing thread only.
  Histogram inspection_ms_, lateness_ms_;
  std::size_t lateness_cursor_ = 0;
  const plc_io::Clock* wall_clock_ = nullptr;
  std::map<plc_io::FaultCode, std::int64_t> fault_since_;  // active faults, since when
  std::uint64_t version_ = 0, frames_published_ = 0;
  std::uint64_t frames_at_rate_ = 0;
  double frame_rate_hz_ = 0.0;
  std::chrono::steady_clock::time_point next_status_{}, next_frame_{}, rate_since_{};
  // Shared.
  mutable std::mutex mutex_;
  std::shared_ptr<const LiveStatus> status_;
  std::shared_ptr<const LiveFrame> frame_;
};

// The wall clock in ms since the epoch (what browsers' Date.now() reads).
std::int64_t unix_ms_now();

}  // namespace cell::services
