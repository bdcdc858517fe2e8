#pragma once
// The durable record of what the cell decided (docs/records.md): one row per part, the cell's
// events (start, stop, recipe change, fault, recovery, counter reset, line file or calibration
// change), and the counters by shift, by recipe and for the cell's lifetime, all in one SQLite
// file (WAL, synchronous=FULL). A batch of entries is one transaction: its rows and the counters
// they bump commit together or not at all, so the counters always equal the records. The schema
// is versioned (PRAGMA user_version) and migrated when the file is opened, from the first cell's
// schema too. The store owns no thread: Records (records.hpp) writes it from its own, and the
// commands read it (`cell events`, `cell show`, `cell counters`).
#include <array>
#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "cell/line/cell_loop.hpp"

struct sqlite3;

namespace cell::services {

// The line's own types, as the services speak of them.
using line::PartEvent;

class EventStoreError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

inline constexpr int kSchemaVersion = 2;  // 1: the first cell's (parts + global counters)

// The counters every scope holds, in the order they print: one list, from which the writes, the
// reads and the commands follow.
inline constexpr std::array<std::string_view, 13> kCounterNames = {
    "total",          "accepted",          "rejected",        "rejected.no_match",
    "rejected.low_score", "rejected.defect", "rejected.size", "rejected.not_inspected",
    "rejected.missing_hole", "rejects_fired",  "rejects_confirmed", "rejects_unconfirmed", "faults"};

struct BoxPx {
  double x = 0, y = 0, width = 0, height = 0;  // image pixels
};

struct DefectRecord {
  BoxPx box;
  double area_mm2 = 0;
};

// One part's record. Written from a PartEvent when the verdict is given; the reject's firing and
// confirmation come later and update it.
struct PartRecord {
  std::uint64_t seq = 0;      // the record's number, 1, 2, ... over the database's life
  std::uint64_t run = 0;      // the cell's start it belongs to (the `start` event's run)
  std::uint32_t batch = 0;    // the loop within the run (a product of the simulated line)
  std::int64_t time_ns = 0;   // wall clock (ns since 1970, UTC) when the verdict was given
  std::string shift;          // local start of its shift, "YYYY-MM-DD HH:MM"
  std::string recipe;
  int recipe_number = 0;
  std::string recipe_version;  // a digest of the recipe's files (recipe_version_of)
  std::string method;          // l1, l2, ncc
  PartEvent event;             // what the loop decided, with the loop's own sequence number
  std::vector<DefectRecord> defects;
  std::optional<BoxPx> outline;  // the located part's outline box
  std::optional<double> fired_s;      // when the reject pulse went out (the line's clock, as capture)
  std::optional<bool> fire_ok;        // false: the output refused the pulse
  std::optional<bool> confirmed;      // the confirmation sensor saw it within the window
  std::optional<double> confirmed_s;  // the confirmation's edge (the line's clock)
  std::string picture, clip;          // files written for it (may since be removed by the budget)
};

// A reject's pulse went out (or was refused), or its confirmation window closed.
struct PartUpdate {
  enum class Kind { fired, confirmation };
  std::uint64_t seq = 0;
  Kind kind = Kind::fired;
  double at_s = 0;   // the line's clock
  bool ok = false;   // fired: the output took it; confirmation: confirmed
};

struct CellEvent {
  std::uint64_t id = 0;
  std::int64_t time_ns = 0;
  std::uint64_t run = 0;
  std::string kind;    // start, stop, recipe_change, fault, recovery, counter_reset, ...
  std::string who;     // who asked (plc, control channel, maintenance's user), when someone did
  std::string detail;
  std::string recipe;  // the active recipe: a fault counts in its counters
  std::string shift;   // the shift it happened in: a fault counts in its counters
};

// Zeroes every counter but the lifetime ones, recorded with who and why.
struct CounterReset {
  std::int64_t time_ns = 0;
  std::uint64_t run = 0;  // the cell's run it came from; 0 from maintenance's command
  std::string who, why;
};

using StoreEntry = std::variant<PartRecord, PartUpdate, CellEvent, CounterReset>;

struct PartQuery {
  std::optional<std::int64_t> since_ns, until_ns;  // [since, until), wall clock
  std::optional<std::string> reason, recipe;
  std::optional<bool> accepted;
  std::size_t limit = 100;
  bool oldest_first = false;
};

struct EventQuery {
  std::optional<std::int64_t> since_ns, until_ns;
  std::optional<std::string> kind;
  std::size_t limit = 100;
};

struct CounterSet {
  std::string scope;  // lifetime, shift, recipe
  std::string key;    // "" for lifetime; the shift's start; the recipe's name
  std::map<std::string, std::uint64_t> values;  // every name of kCounterNames
};

struct StoredReset {
  std::int64_t time_ns = 0;
  std::string who, why;
  std::uint64_t after_seq = 0;  // the last record counted before it
};

class EventStore {
 public:
  // cell: the running cell's writer (one per database: a second cell on it is refused);
  // maintenance: writes beside a running cell (a counter reset); read_only: the queries.
  enum class Access { cell, maintenance, read_only };
  // Opens the database (writing: creating it, migrating an older schema). Throws EventStoreError
  // naming the file.
  explicit EventStore(const std::filesystem::path& file, Access access = Access::read_only);
  ~EventStore();
  EventStore(const EventStore&) = delete;
  EventStore& operator=(const EventStore&) = delete;

  // Writes the entries in one transaction, in order. Parts must come with ascending seq (from
  // next_seq()). Throws EventStoreError when it cannot commit; nothing of the batch is then kept.
  void write(std::span<const StoreEntry> entries);
  // The number the next part record gets.
  std::uint64_t next_seq() const;
  // The number of the next run (a cell's start).
  std::uint64_t next_run() const;

  std::vector<PartRecord> parts(const PartQuery& q) const;
  std::optional<PartRecord> part(std::uint64_t seq) const;
  std::vector<CellEvent> events(const EventQuery& q) const;
  // The counter sets of `scope` (all scopes when none), newest shift first.
  std::vector<CounterSet> counters(std::optional<std::string> scope = std::nullopt) const;
  std::vector<StoredReset> resets() const;
  std::optional<std::string> meta(const std::string& key) const;
  void set_meta(const std::string& key, const std::string& value);  // its own transaction
  // Caps the database at this many pages (PRAGMA max_page_count, this connection): writes past it
  // fail as on a full disk. For a cell that must keep its database small, and for tests.
  void set_max_pages(std::uint64_t pages);
  // "ok", or SQLite's list of what is wrong.
  std::string integrity_check() const;
  const std::filesystem::path& file() const { return file_; }

 private:
  class Writer;
  void exec(const char* sql) const;
  void open_schema();
  void migrate_from_1();

  std::filesystem::path file_;
  sqlite3* db_ = nullptr;
  int lock_fd_ = -1;
  std::uint64_t next_seq_ = 1;
};

// A short digest of a recipe's files (recipe.yaml and its images), so a record says which
// teaching of the recipe judged it: the same files give the same version.
std::string recipe_version_of(const std::filesystem::path& recipe_folder);
// The same digest of one file ("missing" when it cannot be read).
std::string file_version_of(const std::filesystem::path& file);

// A reason's name back to the line's reason (unknown names: not_inspected).
line::Reason reason_from(std::string_view name);

}  // namespace cell::services
