#pragma once
// The durable record of what the cell decided: one row per verdict and the running counters,
// written in one SQLite transaction per part (WAL, synchronous=FULL) before the verdict is
// reported to anyone, so a crash or a power cut loses nothing that was reported. Maintenance reads
// the reject history from it (`cell history`).
#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "cell/line/cell_loop.hpp"

struct sqlite3;
struct sqlite3_stmt;

namespace cell::services {

// The line's own types, as the services speak of them.
using line::PartEvent;

class EventStoreError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct StoredPart {
  std::uint64_t seq = 0;
  std::string recipe;
  double capture_time_s = 0;
  double belt_u_mm = 0;
  std::string verdict;
  std::string reason;
  double score = 0;
  int defects = 0;
  double defect_area_mm2 = 0;
};

class EventStore {
 public:
  // Opens (creating if needed) the database. Throws EventStoreError naming the file.
  explicit EventStore(const std::filesystem::path& file);
  ~EventStore();
  EventStore(const EventStore&) = delete;
  EventStore& operator=(const EventStore&) = delete;

  // Appends the verdict and bumps its counters in one durable transaction. Returns the stored
  // sequence number (continuing across restarts). Throws EventStoreError if the write fails: a
  // verdict that could not be recorded must not be reported.
  std::uint64_t record(const PartEvent& e, const std::string& recipe);

  // The persisted counters, by name (total, accepted, rejected, reject.<reason>).
  std::map<std::string, std::uint64_t> counters() const;
  void reset_counters();

  // The most recent verdicts, newest first; only rejects when `rejects_only`.
  std::vector<StoredPart> history(std::size_t limit, bool rejects_only,
                                  std::optional<std::string> reason = std::nullopt) const;

  std::uint64_t last_sequence() const;

 private:
  void exec(const char* sql) const;
  void bump(const std::string& name);

  std::filesystem::path file_;
  sqlite3* db_ = nullptr;
  sqlite3_stmt* insert_ = nullptr;
  sqlite3_stmt* bump_ = nullptr;
};

}  // namespace cell::services
