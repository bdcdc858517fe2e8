#pragma once
// What the HMI and `cell report` read of the records: counters by shift, recipe and reason, the
// reject rate over time, event search, reject pictures, and the log of changes (who switched a
// recipe, who reset the counters). One interface, so the pages do not know how the records are
// kept: SqliteRecords reads the event store's database as it is today (its `parts` table), and a
// richer store implements the same calls.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace cell::services {

struct TimeRange {
  std::optional<double> from_unix_s, to_unix_s;  // none: open
};

// When each shift starts, in minutes after local midnight, ascending (e.g. 06:00, 14:00, 22:00).
// A time belongs to the last shift started before it (the day's last one runs past midnight).
struct ShiftPlan {
  std::vector<int> start_minutes{6 * 60, 14 * 60, 22 * 60};
};

// "HH:MM" -> minutes, or nullopt.
std::optional<int> parse_shift_start(const std::string& text);

// The shift a time falls in: its label ("2024-03-01 shift 2 (14:00)") and start.
struct ShiftOf {
  std::string label;
  double start_unix_s = 0;
};
// `local_offset_s` maps a time to local time (the offset of the zone at that time): injected so the
// computation is pure; local_offset_s(t) of the machine's zone by default.
ShiftOf shift_of(double unix_s, const ShiftPlan& plan, const std::function<long(double)>& local_offset_s = {});

enum class Grouping { shift, recipe, reason };
std::optional<Grouping> grouping_from(const std::string& name);

struct CounterRow {
  std::string key;        // the shift's label, the recipe's name, or the reason
  std::uint64_t parts = 0, accepted = 0, rejected = 0;
  double first_unix_s = 0;
};

struct RateBucket {
  double start_unix_s = 0;
  std::uint64_t parts = 0, rejected = 0;
};

struct EventQuery {
  TimeRange range;
  std::optional<std::string> reason, recipe, verdict;  // verdict: accept or reject
  std::size_t limit = 100;                             // newest first
};

struct EventRow {
  std::uint64_t seq = 0;
  std::string recipe;
  double time_unix_s = 0;            // when it was recorded (wall clock)
  std::string verdict, reason;
  double score = 0;
  int defects = 0;
  double defect_area_mm2 = 0;
  double size_along_mm = 0, size_across_mm = 0;
  std::optional<double> processing_ms;    // when the records keep it
  std::optional<double> reject_error_mm;  // the arm's strike off the part's edge, when known
};

struct ChangeRecord {
  double time_unix_s = 0;
  std::string who;       // the role (operator, maintenance) and where from
  std::string what;      // "recipe switch", "counter reset"
  std::string detail;    // the outcome, as the cell answered
  bool done = false;     // applied (false: refused)
};

class Records {
 public:
  virtual ~Records() = default;
  virtual std::vector<CounterRow> counters(Grouping by, const TimeRange& range, const ShiftPlan& plan) const = 0;
  virtual std::vector<RateBucket> reject_rate(const TimeRange& range, double bucket_s) const = 0;
  virtual std::vector<EventRow> search(const EventQuery& q) const = 0;
  // The reject's picture as JPEG bytes with its outline and defects drawn, if kept.
  virtual std::optional<std::vector<unsigned char>> picture(std::uint64_t seq) const = 0;
  virtual void record_change(const ChangeRecord& c) = 0;
  virtual std::vector<ChangeRecord> changes(std::size_t limit) const = 0;  // newest first
};

// The records as main's event store keeps them: a read-only SQLite connection of its own (WAL lets
// it read while the loop writes), the changes in a JSON-lines file beside the database, and the
// pictures from `pictures` (the live feed's recent ones; the store keeps none).
std::unique_ptr<Records> open_sqlite_records(
    const std::filesystem::path& db, const std::filesystem::path& changes_file,
    std::function<std::optional<std::vector<unsigned char>>(std::uint64_t)> pictures = {});

}  // namespace cell::services
