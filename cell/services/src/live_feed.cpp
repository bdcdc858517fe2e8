#include "cell/services/live_feed.hpp"

#include <algorithm>

namespace cell::services {
namespace {

using Clock = std::chrono::steady_clock;

// What each fault means to the people at the line: one place, read by the banner and /metrics.
struct FaultText {
  const char* code;
  const char* title;
  const char* what_to_do;
};

constexpr FaultText kFaultTexts[] = {
    {"camera", "Camera silent",
     "No frames are coming: check the camera's power, cable and trigger. Parts leaving meanwhile are rejected as "
     "not_inspected; the fault clears with the next frame."},
    {"plc_watchdog", "PLC heartbeat stopped",
     "The PLC stopped incrementing its heartbeat: nobody hears the verdicts, so every part is rejected. Check the "
     "PLC program and its network link; the fault clears when the heartbeat resumes."},
    {"reject_confirm", "Reject not confirmed",
     "A reject pulse was not seen by the sensor at the arm within its window. Check the arm, its air and its sensor "
     "(jam, bin full), then clear the fault from the PLC (control bit 3)."},
    {"reject_output", "Reject output refused a pulse",
     "The reject output (GPIO or remote I/O) refused a pulse: check its link and wiring, then clear the fault from "
     "the PLC (control bit 3)."},
    {"loop_behind", "Frame loop behind",
     "Frames were processed too late after their exposure; every part is rejected until the loop keeps up. Lower the "
     "belt speed or frame rate, or relieve the CPU. It clears by itself."},
    {"frames_lost", "Frames lost",
     "Frames went missing where a part could have crossed the zone unseen; every part is rejected for a while. Check "
     "the camera link for packet loss. It clears by itself."},
    {"reject_late", "Reject too late",
     "A verdict or a pulse came after its part had passed the arm; every part is rejected for a while. Slow the belt "
     "or move the arm downstream. It clears by itself."},
    {"part_lost", "Part seen too rarely",
     "A part crossed the zone seen too few times to judge (rejected as not inspected); every part is rejected for a "
     "while. Check the frame rate against the belt speed, and the lighting. It clears by itself."},
    {"record", "Records not written",
     "A verdict could not be recorded (disk full, database fault); the cell is in its safe state. Free the disk or "
     "check the database (`cell events`), then clear the fault from the PLC."},
};

const FaultText& text_of(const std::string& code) {
  for (const FaultText& t : kFaultTexts)
    if (code == t.code) return t;
  return kFaultTexts[0];
}

}  // namespace

std::vector<std::string> fault_codes() {
  std::vector<std::string> out;
  for (const FaultText& t : kFaultTexts) out.emplace_back(t.code);
  return out;
}

std::int64_t unix_ms_now() {
  using namespace std::chrono;
  return duration_cast<milliseconds>(system_clock::now().time_since_epoch()).count();
}

Histogram::Histogram(std::vector<double> bounds) : upper_bounds(std::move(bounds)), counts(upper_bounds.size() + 1, 0) {}

void Histogram::add(double v) {
  const auto i = std::lower_bound(upper_bounds.begin(), upper_bounds.end(), v) - upper_bounds.begin();
  ++counts[static_cast<std::size_t>(i)];
  sum += v;
  ++count;
}

std::vector<double> inspection_buckets_ms() { return {0.1, 0.25, 0.5, 1, 2, 5, 10, 25, 50, 100, 250}; }
std::vector<double> lateness_buckets_ms() { return {0.05, 0.1, 0.25, 0.5, 1, 2, 5, 10, 25, 50}; }

LiveFeed::LiveFeed(LiveFeedConfig config)
    : config_(std::move(config)), inspection_ms_(inspection_buckets_ms()), lateness_ms_(lateness_buckets_ms()) {}

void LiveFeed::on_verdict(const line::PartEvent& e, const camera::Frame*, const line::Inspection*) {
  if (e.processing_ms > 0) inspection_ms_.add(e.processing_ms);
}

void LiveFeed::on_view(const line::FrameView& view) {
  const auto now = Clock::now();
  const std::int64_t age_ns = wall_clock_ != nullptr ? wall_clock_->now() - view.frame.exposure : 0;
  const std::int64_t capture_ms = unix_ms_now() - age_ns / 1'000'000;
  if (now < next_frame_) return;
  next_frame_ = now + config_.frame_interval;
  auto f = std::make_shared<LiveFrame>();
  f->number = ++frames_published_;
  f->camera_sequence = view.frame.sequence;
  f->capture_unix_ms = capture_ms;
  f->image = view.frame.image.clone();
  f->parts = view.parts;
  std::lock_guard lock(mutex_);
  frame_ = std::move(f);
}

void LiveFeed::note_faults(const line::CellLoop& loop, const PlcLink* plc, bool camera_ok, std::int64_t now_ms) {
  const line::LoopFaults f = loop.faults();
  const std::pair<const char*, bool> active[] = {
      {"camera", !camera_ok},
      {"plc_watchdog", plc != nullptr && plc->state().watchdog_expired},
      {"reject_confirm", f.reject_confirm},
      {"reject_output", f.reject_output},
      {"loop_behind", f.loop_behind},
      {"frames_lost", f.frames_lost},
      {"reject_late", f.reject_late},
      {"part_lost", f.part_lost},
      {"record", f.record},
  };
  for (const auto& [code, on] : active) {
    if (!on) fault_since_.erase(code);
    else fault_since_.try_emplace(code, now_ms);
  }
}

void LiveFeed::on_cycle(const line::CellLoop& loop, const line::Counters& counters, const std::string& recipe,
                        int recipe_number, const PlcLink* plc, bool running) {
  const auto now = Clock::now();
  if (now < next_status_) return;
  next_status_ = now + config_.status_interval;
  auto s = std::make_shared<LiveStatus>();
  s->counters = counters;
  const line::Counters c = loop.counters();
  // The camera is silent when grabs failed since the last status and no frame came meanwhile.
  const bool new_faults = c.camera_faults > camera_faults_seen_ || c.camera_faults < camera_faults_seen_;
  if (c.frames > frames_at_rate_) camera_ok_ = true;
  else if (new_faults) camera_ok_ = false;
  camera_faults_seen_ = c.camera_faults;
  const double dt = std::chrono::duration<double>(now - rate_since_).count();
  if (c.frames < frames_at_rate_) frames_at_rate_ = 0;  // the counters were reset
  if (rate_since_ != Clock::time_point{} && dt > 0)
    frame_rate_hz_ = static_cast<double>(c.frames - frames_at_rate_) / dt;
  frames_at_rate_ = c.frames;
  rate_since_ = now;
  for (const float ms : loop.fire_lateness_since(lateness_cursor_)) lateness_ms_.add(ms);
  const std::int64_t now_ms = unix_ms_now();
  note_faults(loop, plc, camera_ok_, now_ms);
  s->version = ++version_;
  s->published_unix_ms = now_ms;
  s->cell = config_.cell;
  s->running = running;
  s->recipe = recipe;
  s->recipe_number = recipe_number;
  s->safe_state = loop.in_safe_state();
  s->camera_ok = camera_ok_;
  if (plc != nullptr) s->plc = plc->state();
  s->belt_speed_mm_s = loop.belt_speed_mm_s();
  s->frame_rate_hz = running ? frame_rate_hz_ : 0.0;
  for (const auto& [code, since] : fault_since_) {
    const FaultText& t = text_of(code);
    s->faults.push_back({t.code, t.title, t.what_to_do, since});
  }
  std::sort(s->faults.begin(), s->faults.end(), [](const auto& a, const auto& b) { return a.since_unix_ms < b.since_unix_ms; });
  s->inspection_ms = inspection_ms_;
  s->reject_lateness_ms = lateness_ms_;
  std::lock_guard lock(mutex_);
  status_ = std::move(s);
}

void LiveFeed::on_batch_end() {
  lateness_cursor_ = 0;
  frames_at_rate_ = camera_faults_seen_ = 0;
  rate_since_ = {};
  next_status_ = {};  // the next loop's first cycle publishes
}

std::shared_ptr<const LiveStatus> LiveFeed::status() const {
  std::lock_guard lock(mutex_);
  return status_;
}

std::shared_ptr<const LiveFrame> LiveFeed::frame() const {
  std::lock_guard lock(mutex_);
  return frame_;
}

}  // namespace cell::services
