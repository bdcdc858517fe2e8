// The HMI's and the report's reading of the records, over the records' own queries (EventStore).
#include "cell/services/records_view.hpp"

#include <algorithm>
#include <cmath>
#include <ctime>
#include <fstream>
#include <iterator>
#include <map>

namespace cell::services {
namespace {

constexpr std::size_t kAll = 10'000'000;  // "every part in the range": the store wants a limit

double unix_s(std::int64_t ns) { return static_cast<double>(ns) * 1e-9; }

std::optional<std::int64_t> ns_of(const std::optional<double>& s) {
  return s ? std::optional(static_cast<std::int64_t>(std::llround(*s * 1e9))) : std::nullopt;
}

EventRow row_of(const PartRecord& r) {
  EventRow e;
  e.seq = r.seq;
  e.recipe = r.recipe;
  e.time_unix_s = unix_s(r.time_ns);
  e.verdict = r.event.verdict.accept ? "accept" : "reject";
  e.reason = line::to_string(r.event.verdict.reason);
  e.score = r.event.score;
  e.defects = r.event.defect_count;
  e.defect_area_mm2 = r.event.defect_area_mm2;
  e.size_along_mm = r.event.size_along_mm;
  e.size_across_mm = r.event.size_across_mm;
  e.processing_ms = r.event.processing_ms;
  e.picture = !r.picture.empty();
  return e;
}

}  // namespace

std::optional<Grouping> grouping_from(const std::string& name) {
  if (name == "shift") return Grouping::shift;
  if (name == "recipe") return Grouping::recipe;
  if (name == "reason") return Grouping::reason;
  return std::nullopt;
}

std::optional<double> shift_start_unix_s(const std::string& shift) {
  std::tm t{};
  const char* end = ::strptime(shift.c_str(), "%Y-%m-%d %H:%M", &t);
  if (end == nullptr || *end != '\0') return std::nullopt;
  t.tm_isdst = -1;  // the zone's own rule at that date
  return static_cast<double>(std::mktime(&t));
}

RecordsView::RecordsView(const std::filesystem::path& db, std::filesystem::path pictures_folder)
    : pictures_(std::move(pictures_folder)), store_(std::make_unique<EventStore>(db, EventStore::Access::read_only)) {}

std::vector<PartRecord> RecordsView::parts_in(const TimeRange& range, std::size_t limit) const {
  PartQuery q;
  q.since_ns = ns_of(range.from_unix_s);
  q.until_ns = ns_of(range.to_unix_s);
  q.limit = limit;
  q.oldest_first = true;
  std::lock_guard lock(mutex_);
  return store_->parts(q);
}

std::vector<CounterRow> RecordsView::counters(Grouping by, const TimeRange& range) const {
  std::map<std::string, CounterRow> rows;
  for (const PartRecord& r : parts_in(range, kAll)) {
    const std::string key = by == Grouping::shift    ? r.shift
                            : by == Grouping::recipe ? r.recipe
                                                     : std::string(line::to_string(r.event.verdict.reason));
    CounterRow& row = rows[key];
    if (row.parts++ == 0) {
      row.key = key;
      row.first_unix_s = unix_s(r.time_ns);
    }
    ++(r.event.verdict.accept ? row.accepted : row.rejected);
  }
  std::vector<CounterRow> out;
  for (auto& [key, row] : rows) out.push_back(std::move(row));
  return out;
}

std::vector<RateBucket> RecordsView::reject_rate(const TimeRange& range, double bucket_s) const {
  std::map<std::int64_t, RateBucket> buckets;
  for (const PartRecord& r : parts_in(range, kAll)) {
    const auto b = static_cast<std::int64_t>(std::floor(unix_s(r.time_ns) / bucket_s));
    RateBucket& x = buckets[b];
    x.start_unix_s = static_cast<double>(b) * bucket_s;
    ++x.parts;
    if (!r.event.verdict.accept) ++x.rejected;
    if (std::find(x.recipes.begin(), x.recipes.end(), r.recipe) == x.recipes.end()) x.recipes.push_back(r.recipe);
  }
  std::vector<RateBucket> out;
  for (auto& [b, x] : buckets) out.push_back(x);
  return out;
}

std::vector<EventRow> RecordsView::search(const EventSearch& s) const {
  PartQuery q;
  q.since_ns = ns_of(s.range.from_unix_s);
  q.until_ns = ns_of(s.range.to_unix_s);
  q.reason = s.reason;
  q.recipe = s.recipe;
  if (s.verdict) q.accepted = *s.verdict == "accept";
  q.limit = s.limit;
  std::vector<PartRecord> parts;
  {
    std::lock_guard lock(mutex_);
    parts = store_->parts(q);
  }
  std::vector<EventRow> out;
  for (const PartRecord& r : parts) out.push_back(row_of(r));
  return out;
}

std::optional<std::vector<unsigned char>> RecordsView::picture(std::uint64_t seq) const {
  std::optional<PartRecord> r;
  {
    std::lock_guard lock(mutex_);
    r = store_->part(seq);
  }
  if (!r || r->picture.empty()) return std::nullopt;
  std::filesystem::path file = r->picture;
  if (!std::filesystem::exists(file)) file = pictures_ / file.filename();  // the folder moved with the db
  std::ifstream in(file, std::ios::binary);
  if (!in) return std::nullopt;  // removed by the disk budget
  return std::vector<unsigned char>(std::istreambuf_iterator<char>(in), {});
}

std::vector<ChangeRecord> RecordsView::changes(std::size_t limit) const {
  std::vector<CellEvent> events;
  {
    std::lock_guard lock(mutex_);
    for (const char* kind : {"recipe_change", "counter_reset", kRefusedChange}) {
      EventQuery q;
      q.kind = kind;
      q.limit = limit;
      for (CellEvent& e : store_->events(q)) events.push_back(std::move(e));
    }
  }
  std::sort(events.begin(), events.end(), [](const CellEvent& a, const CellEvent& b) { return a.id > b.id; });
  if (events.size() > limit) events.resize(limit);
  std::vector<ChangeRecord> out;
  for (const CellEvent& e : events)
    out.push_back({unix_s(e.time_ns), e.who, e.kind, e.detail, e.kind != kRefusedChange});
  return out;
}

}  // namespace cell::services
