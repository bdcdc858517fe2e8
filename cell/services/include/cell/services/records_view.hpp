#pragma once
// What the HMI and `cell report` read of the records (records.hpp writes them; this reads the same
// database on a read-only connection of its own, WAL letting it read while the writer commits):
// counters by shift, recipe and reason, the reject rate over time, event search, the reject
// pictures the records drew, and the changes made (the cell events that name who asked). Shifts
// are the records' own (RecordsConfig::shifts): a part carries the shift it was counted in.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "cell/services/event_store.hpp"

namespace cell::services {

struct TimeRange {
  std::optional<double> from_unix_s, to_unix_s;  // none: open
};

enum class Grouping { shift, recipe, reason };
std::optional<Grouping> grouping_from(const std::string& name);

struct CounterRow {
  std::string key;        // the shift's local start ("2024-03-01 14:00"), the recipe's name, or the reason
  std::uint64_t parts = 0, accepted = 0, rejected = 0;
  double first_unix_s = 0;
};

struct RateBucket {
  double start_unix_s = 0;
  std::uint64_t parts = 0, rejected = 0;
  std::vector<std::string> recipes;  // of its parts, in the order they first came (a switch: two)
};

struct EventSearch {
  TimeRange range;
  std::optional<std::string> reason, recipe, verdict;  // verdict: accept or reject
  std::size_t limit = 100;                             // newest first
};

struct EventRow {
  std::uint64_t seq = 0;
  std::string recipe;
  double time_unix_s = 0;            // when the verdict was given (wall clock)
  std::string verdict, reason;
  double score = 0;
  int defects = 0;
  double defect_area_mm2 = 0;
  double size_along_mm = 0, size_across_mm = 0;
  std::optional<double> processing_ms;
  std::optional<double> reject_error_mm;  // the arm's strike off the part's edge, when known
  bool picture = false;                   // the records drew one (it may since be removed by the budget)
};

// A change someone made (a recipe switch, a counter reset, one refused), as its cell event says.
struct ChangeRecord {
  double time_unix_s = 0;
  std::string who;
  std::string what;    // the event's kind: recipe_change, counter_reset, refused_change
  std::string detail;
  bool done = false;   // applied (false: refused)
};

// The event kinds that are someone's change.
inline constexpr const char* kRefusedChange = "refused_change";

class RecordsView {
 public:
  // Opens `db` read-only (throws EventStoreError naming it); pictures from `pictures_folder`.
  RecordsView(const std::filesystem::path& db, std::filesystem::path pictures_folder);
  std::vector<CounterRow> counters(Grouping by, const TimeRange& range) const;
  std::vector<RateBucket> reject_rate(const TimeRange& range, double bucket_s) const;
  std::vector<EventRow> search(const EventSearch& q) const;
  // The reject's picture (JPEG, outline, score and defects drawn by the records), if kept.
  std::optional<std::vector<unsigned char>> picture(std::uint64_t seq) const;
  std::vector<ChangeRecord> changes(std::size_t limit) const;  // newest first

 private:
  std::vector<PartRecord> parts_in(const TimeRange& range, std::size_t limit) const;
  std::filesystem::path pictures_;
  mutable std::mutex mutex_;  // one connection, many server threads
  std::unique_ptr<EventStore> store_;
};

// The local start of the shift named "YYYY-MM-DD HH:MM" (as shift_of names it), seconds since 1970.
std::optional<double> shift_start_unix_s(const std::string& shift);

}  // namespace cell::services
