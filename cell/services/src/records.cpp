#include "cell/services/records.hpp"

#include <chrono>
#include <optional>
#include <stdexcept>

#include <fmt/format.h>

#include "plc_io/log.hpp"

namespace cell::services {
namespace {

// Handed over but not written: past this many the writer is falling behind the line (a slow or
// failing disk), which is the record fault too. Nothing is dropped meanwhile.
constexpr std::size_t kBehindEntries = 20000;
// Pulses and confirmations can come before the part's record is handed over (a strike due at
// once): at most this many wait for it.
constexpr std::size_t kEarlyUpdates = 1024;

std::int64_t system_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::string file_note(const std::filesystem::path& file) {
  if (file.empty()) return "none";
  return fmt::format("{} ({})", file.string(), file_version_of(file));
}

}  // namespace

Records::Records(std::unique_ptr<EventStore> store, RecordsConfig config, Publish publish, WallClock clock)
    : store_(std::move(store)),
      config_(std::move(config)),
      publish_(std::move(publish)),
      clock_(clock ? std::move(clock) : WallClock(system_now_ns)) {
  if (const std::string why = validate(config_); !why.empty()) throw std::invalid_argument("records." + why);
  shift_starts_ = *shift_starts_min(config_.shifts);
  db_ = store_->file();
  run_ = store_->next_run();
  next_seq_ = store_->next_seq();
}

Records::~Records() { stop("the cell stopped"); }

std::int64_t Records::now_ns() const { return clock_(); }

void Records::start(const StartInfo& info) {
  const std::int64_t now = now_ns();
  const std::string shift = shift_of(now, shift_starts_);
  std::vector<StoreEntry> entries;
  auto add = [&](const char* kind, std::string detail) {
    entries.emplace_back(CellEvent{0, now, run_, kind, "", std::move(detail), "", shift});
  };
  std::string detail = fmt::format("{}: run {}, line file {}{}", info.cell, run_, file_note(info.line_file),
                                   info.detail.empty() ? "" : "; " + info.detail);
  // The last run's last event (maintenance's, of run 0, are not a run's): a stop, unless it was
  // killed. Its starts and stops bound it, so these two kinds are enough to look at.
  std::optional<CellEvent> last;
  for (const char* kind : {"start", "stop"}) {
    EventQuery q;
    q.kind = kind;
    q.limit = 1;
    for (CellEvent& e : store_->events(q))
      if (!last || e.id > last->id) last = std::move(e);
  }
  if (last && last->kind != "stop")
    detail += fmt::format("; run {} ended without a stop (killed or power lost)", last->run);
  add("start", detail);
  // The files the cell runs from, against what the last start ran from.
  for (const auto& [key, kind, file] : {std::tuple{"line_file", "line_file_change", info.line_file},
                                        std::tuple{"calibration", "calibration_change", info.calibration_file}}) {
    const std::string now_note = file_note(file);
    const auto before = store_->meta(key);
    if (before && *before != now_note) add(kind, fmt::format("{} -> {}", *before, now_note));
  }
  store_->write(entries);
  store_->set_meta("line_file", file_note(info.line_file));
  store_->set_meta("calibration", file_note(info.calibration_file));
  std::lock_guard lock(mutex_);
  started_ = true;
  writer_ = std::thread([this] { write_loop(); });
}

void Records::stop(const std::string& why) {
  {
    std::lock_guard lock(mutex_);
    if (stopped_) return;
    stopped_ = true;
    if (!started_) return;
    enqueue(CellEvent{0, now_ns(), run_, "stop", "", why, "", ""});
    stopping_ = true;
  }
  wake_.notify_all();
  writer_.join();
}

void Records::enqueue(StoreEntry entry) {
  pending_.push_back(std::move(entry));
  ++handed_;
  if (pending_.size() > kBehindEntries && !health_.fault) {
    health_.fault = true;
    health_.last_error = fmt::format("the writer is behind: {} entries waiting for the disk", pending_.size());
    plc_io::logger("records")->error("{}: {}", db_.string(), health_.last_error);
  }
}

std::uint64_t Records::submit(PartRecord r) {
  std::uint64_t seq = 0;
  {
    std::lock_guard lock(mutex_);
    seq = r.seq = next_seq_++;
    r.run = run_;
    r.time_ns = now_ns();
    const auto key = std::pair(r.batch, r.event.part_id);
    const bool expects_pulse = !r.event.verdict.accept && r.event.reject_scheduled;
    if (expects_pulse) {
      // A new loop's parts: the last loop's rejects are all decided (its finish() waited for them).
      if (!open_rejects_.empty() && open_rejects_.begin()->first.first != r.batch) open_rejects_.clear();
      open_rejects_[key] = seq;
    }
    enqueue(std::move(r));
    if (auto it = early_.find(key); it != early_.end()) {
      for (PartUpdate u : it->second) {
        u.seq = seq;
        enqueue(u);
      }
      early_.erase(it);
    }
  }
  wake_.notify_one();
  return seq;
}

std::uint64_t Records::next_seq() const {
  std::lock_guard lock(mutex_);
  return next_seq_;
}

void Records::update(Update u) {
  {
    std::lock_guard lock(mutex_);
    const auto key = std::pair(u.batch, u.part_id);
    const auto it = open_rejects_.find(key);
    if (it == open_rejects_.end()) {
      if (early_.size() < kEarlyUpdates) early_[key].push_back(u.update);
      return;
    }
    u.update.seq = it->second;
    if (u.update.kind == PartUpdate::Kind::confirmation) open_rejects_.erase(it);
    enqueue(u.update);
  }
  wake_.notify_one();
}

void Records::fired(std::uint32_t batch, std::uint64_t part_id, double at_s, bool ok) {
  update({batch, part_id, PartUpdate{0, PartUpdate::Kind::fired, at_s, ok}});
}

void Records::confirmation(std::uint32_t batch, std::uint64_t part_id, bool confirmed, double at_s) {
  update({batch, part_id, PartUpdate{0, PartUpdate::Kind::confirmation, at_s, confirmed}});
}

void Records::event(std::string kind, std::string who, std::string detail, std::string recipe) {
  {
    std::lock_guard lock(mutex_);
    enqueue(CellEvent{0, now_ns(), run_, std::move(kind), std::move(who), std::move(detail), std::move(recipe), ""});
  }
  wake_.notify_one();
}

void Records::reset_counters(std::string who, std::string why) {
  {
    std::lock_guard lock(mutex_);
    enqueue(CounterReset{now_ns(), run_, std::move(who), std::move(why)});
  }
  wake_.notify_one();
}

void Records::flush() {
  std::unique_lock lock(mutex_);
  if (!started_ || stopped_) return;
  const std::uint64_t upto = handed_;
  wake_.notify_one();
  written_.wait(lock, [&] { return written_upto_ >= upto; });
}

RecordsHealth Records::health() const {
  std::lock_guard lock(mutex_);
  RecordsHealth h = health_;
  h.queued = pending_.size();
  return h;
}

void Records::clear_fault() {
  std::lock_guard lock(mutex_);
  health_.fault = false;
}

void Records::write_loop() {
  std::vector<StoreEntry> batch;
  for (;;) {
    std::size_t handed = 0;
    {
      std::unique_lock lock(mutex_);
      wake_.wait(lock, [&] { return !pending_.empty() || stopping_; });
      if (pending_.empty()) return;
      batch.swap(pending_);
      handed = batch.size();  // what flush() waits for: the note below was never handed over
      // A failure is told in the next batch that commits, as a fault of its own.
      if (!fault_note_.empty()) {
        batch.insert(batch.begin(), CellEvent{0, now_ns(), run_, "fault", "", fault_note_, "", ""});
        fault_note_.clear();
      }
    }
    write_batch(batch);
    {
      std::lock_guard lock(mutex_);
      written_upto_ += handed;
    }
    written_.notify_all();
    batch.clear();
  }
}

void Records::write_batch(std::vector<StoreEntry>& batch) {
  // The shift of each entry, from its wall time (off the frame thread).
  for (StoreEntry& e : batch) {
    if (auto* p = std::get_if<PartRecord>(&e)) p->shift = shift_of(p->time_ns, shift_starts_);
    if (auto* c = std::get_if<CellEvent>(&e); c && c->shift.empty()) c->shift = shift_of(c->time_ns, shift_starts_);
  }
  try {
    store_->write(batch);
  } catch (const std::exception& e) {
    fail_batch(batch, e.what());
    return;
  }
  std::vector<PartRecord> parts;
  for (StoreEntry& e : batch)
    if (auto* p = std::get_if<PartRecord>(&e)) parts.push_back(std::move(*p));
  {
    std::lock_guard lock(mutex_);
    ++health_.batches;
    health_.parts += parts.size();
    health_.largest_batch = std::max(health_.largest_batch, batch.size());
  }
  if (publish_ && !parts.empty()) publish_(parts);
}

void Records::fail_batch(const std::vector<StoreEntry>& batch, const std::string& why) {
  std::uint64_t parts = 0, first = 0, last = 0;
  for (const StoreEntry& e : batch) {
    if (const auto* p = std::get_if<PartRecord>(&e)) {
      if (parts++ == 0) first = p->seq;
      last = p->seq;
    }
  }
  std::lock_guard lock(mutex_);
  health_.fault = true;
  ++health_.failed_batches;
  health_.unrecorded_parts += parts;
  health_.last_error = why;
  const std::string which = parts == 0 ? "no verdicts" : parts == 1 ? fmt::format("record {}", first)
                                                                   : fmt::format("records {}..{}", first, last);
  fault_note_ = fmt::format("record: a batch of {} entries ({}) could not be written and was not published: {}",
                            batch.size(), which, why);
  plc_io::logger("records")->error("{}", fault_note_);
}

}  // namespace cell::services
