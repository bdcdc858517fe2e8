#include "cell/services/live_feed.hpp"

#include <algorithm>

namespace cell::services {
namespace {

using Clock = std::chrono::steady_clock;

}  // namespace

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

void LiveFeed::note_faults(const plc_io::FaultTable& table, std::int64_t now_ms) {
  for (const FaultText& t : fault_texts()) {
    if (table.is_active(t.code)) fault_since_.try_emplace(t.code, now_ms);
    else fault_since_.erase(t.code);
  }
}

void LiveFeed::on_cycle(const line::CellLoop& loop, const line::Counters& counters, const std::string& recipe,
                        int recipe_number, const PlcLink* plc, const FaultSources& more, bool running) {
  const auto now = Clock::now();
  if (now < next_status_) return;
  next_status_ = now + config_.status_interval;
  auto s = std::make_shared<LiveStatus>();
  s->counters = counters;
  const line::Counters c = loop.counters();
  // The faults and the head as the PLC's map shows them (without a PLC, as it would).
  s->fault_table = plc != nullptr ? plc->faults() : cell_faults(loop.faults(), counters, more);
  s->head = plc != nullptr ? plc->head() : head_published(more.head);
  const double dt = std::chrono::duration<double>(now - rate_since_).count();
  if (c.frames < frames_at_rate_) frames_at_rate_ = 0;  // the counters were reset
  if (rate_since_ != Clock::time_point{} && dt > 0)
    frame_rate_hz_ = static_cast<double>(c.frames - frames_at_rate_) / dt;
  frames_at_rate_ = c.frames;
  rate_since_ = now;
  for (const float ms : loop.fire_lateness_since(lateness_cursor_)) lateness_ms_.add(ms);
  const std::int64_t now_ms = unix_ms_now();
  note_faults(s->fault_table, now_ms);
  s->version = ++version_;
  s->published_unix_ms = now_ms;
  s->cell = config_.cell;
  s->running = running;
  s->recipe = recipe;
  s->recipe_number = recipe_number;
  s->safe_state = loop.in_safe_state();
  s->camera_ok = !s->fault_table.is_active(plc_io::FaultCode::camera);
  if (plc != nullptr) s->plc = plc->state();
  s->belt_speed_mm_s = loop.belt_speed_mm_s();
  s->frame_rate_hz = running ? frame_rate_hz_ : 0.0;
  for (const auto& [code, since] : fault_since_) {
    const FaultText& t = fault_text(code);
    s->faults.push_back({t.name, static_cast<int>(code), t.title, t.what_to_do, since});
  }
  std::stable_sort(s->faults.begin(), s->faults.end(),
                   [](const auto& a, const auto& b) { return a.since_unix_ms < b.since_unix_ms; });
  s->inspection_ms = inspection_ms_;
  s->reject_lateness_ms = lateness_ms_;
  std::lock_guard lock(mutex_);
  status_ = std::move(s);
}

void LiveFeed::on_batch_end() {
  lateness_cursor_ = 0;
  frames_at_rate_ = 0;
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
