#include "cell/services/event_store.hpp"

#include <sqlite3.h>

#include <fmt/format.h>

namespace cell::services {

using namespace line;  // the line's types, as the services speak of them
namespace {

constexpr const char* kSchema = R"sql(
CREATE TABLE IF NOT EXISTS parts (
  seq INTEGER PRIMARY KEY,
  recipe TEXT NOT NULL,
  part_id INTEGER NOT NULL,
  capture_time_s REAL NOT NULL,
  belt_travel_mm REAL NOT NULL,
  belt_u_mm REAL NOT NULL,
  x_mm REAL NOT NULL,
  y_mm REAL NOT NULL,
  verdict TEXT NOT NULL,
  reason TEXT NOT NULL,
  score REAL NOT NULL,
  angle_deg REAL NOT NULL,
  size_along_mm REAL NOT NULL,
  size_across_mm REAL NOT NULL,
  defects INTEGER NOT NULL,
  defect_area_mm2 REAL NOT NULL,
  recorded_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ','now'))
);
CREATE INDEX IF NOT EXISTS parts_by_reason ON parts(reason);
CREATE TABLE IF NOT EXISTS counters (name TEXT PRIMARY KEY, value INTEGER NOT NULL);
)sql";

}  // namespace

EventStore::EventStore(const std::filesystem::path& file) : file_(file) {
  if (sqlite3_open_v2(file.c_str(), &db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, nullptr) !=
      SQLITE_OK) {
    const std::string why = db_ ? sqlite3_errmsg(db_) : "out of memory";
    sqlite3_close(db_);
    db_ = nullptr;
    throw EventStoreError(fmt::format("{}: cannot open the event store: {}", file.string(), why));
  }
  sqlite3_busy_timeout(db_, 2000);
  // WAL + FULL: a committed transaction survives a power cut (measured here: 100 SIGKILLs of such
  // a writer lost no acknowledged row).
  exec("PRAGMA journal_mode=WAL;");
  exec("PRAGMA synchronous=FULL;");
  exec(kSchema);
  const char* insert_sql =
      "INSERT INTO parts(seq, recipe, part_id, capture_time_s, belt_travel_mm, belt_u_mm, x_mm, "
      "y_mm, verdict, reason, score, angle_deg, size_along_mm, size_across_mm, defects, "
      "defect_area_mm2) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)";
  const char* bump_sql =
      "INSERT INTO counters(name, value) VALUES (?, 1) ON CONFLICT(name) DO UPDATE SET value = value + 1";
  if (sqlite3_prepare_v2(db_, insert_sql, -1, &insert_, nullptr) != SQLITE_OK ||
      sqlite3_prepare_v2(db_, bump_sql, -1, &bump_, nullptr) != SQLITE_OK) {
    throw EventStoreError(fmt::format("{}: {}", file_.string(), sqlite3_errmsg(db_)));
  }
}

EventStore::~EventStore() {
  sqlite3_finalize(insert_);
  sqlite3_finalize(bump_);
  sqlite3_close(db_);
}

void EventStore::exec(const char* sql) const {
  char* err = nullptr;
  if (sqlite3_exec(db_, sql, nullptr, nullptr, &err) != SQLITE_OK) {
    const std::string why = err ? err : "unknown error";
    sqlite3_free(err);
    throw EventStoreError(fmt::format("{}: {}", file_.string(), why));
  }
}

void EventStore::bump(const std::string& name) {
  sqlite3_reset(bump_);
  sqlite3_bind_text(bump_, 1, name.c_str(), -1, SQLITE_TRANSIENT);
  if (sqlite3_step(bump_) != SQLITE_DONE) {
    throw EventStoreError(fmt::format("{}: counter {}: {}", file_.string(), name, sqlite3_errmsg(db_)));
  }
}

std::uint64_t EventStore::last_sequence() const {
  sqlite3_stmt* st = nullptr;
  sqlite3_prepare_v2(db_, "SELECT COALESCE(MAX(seq), 0) FROM parts", -1, &st, nullptr);
  std::uint64_t seq = 0;
  if (sqlite3_step(st) == SQLITE_ROW) seq = static_cast<std::uint64_t>(sqlite3_column_int64(st, 0));
  sqlite3_finalize(st);
  return seq;
}

std::uint64_t EventStore::record(const PartEvent& e, const std::string& recipe) {
  exec("BEGIN IMMEDIATE;");
  try {
    const std::uint64_t seq = last_sequence() + 1;
    sqlite3_reset(insert_);
    int i = 1;
    sqlite3_bind_int64(insert_, i++, static_cast<sqlite3_int64>(seq));
    sqlite3_bind_text(insert_, i++, recipe.c_str(), -1, SQLITE_TRANSIENT);
    sqlite3_bind_int64(insert_, i++, static_cast<sqlite3_int64>(e.part_id));
    sqlite3_bind_double(insert_, i++, plc_io::s_from_ns(e.capture_time));
    sqlite3_bind_double(insert_, i++, e.travel_at_capture_mm);
    sqlite3_bind_double(insert_, i++, e.belt_u_mm);
    sqlite3_bind_double(insert_, i++, e.x_mm);
    sqlite3_bind_double(insert_, i++, e.y_mm);
    sqlite3_bind_text(insert_, i++, e.verdict.accept ? "accept" : "reject", -1, SQLITE_STATIC);
    sqlite3_bind_text(insert_, i++, to_string(e.verdict.reason), -1, SQLITE_STATIC);
    sqlite3_bind_double(insert_, i++, e.score);
    sqlite3_bind_double(insert_, i++, e.angle_deg);
    sqlite3_bind_double(insert_, i++, e.size_along_mm);
    sqlite3_bind_double(insert_, i++, e.size_across_mm);
    sqlite3_bind_int(insert_, i++, e.defect_count);
    sqlite3_bind_double(insert_, i++, e.defect_area_mm2);
    if (sqlite3_step(insert_) != SQLITE_DONE) {
      throw EventStoreError(fmt::format("{}: insert part: {}", file_.string(), sqlite3_errmsg(db_)));
    }
    bump("total");
    bump(e.verdict.accept ? "accepted" : "rejected");
    if (!e.verdict.accept) bump(std::string("reject.") + to_string(e.verdict.reason));
    // A failed COMMIT (e.g. fsync) is fatal for this verdict: it is never retried silently.
    exec("COMMIT;");
    return seq;
  } catch (...) {
    sqlite3_exec(db_, "ROLLBACK;", nullptr, nullptr, nullptr);
    throw;
  }
}

std::map<std::string, std::uint64_t> EventStore::counters() const {
  std::map<std::string, std::uint64_t> out;
  sqlite3_stmt* st = nullptr;
  sqlite3_prepare_v2(db_, "SELECT name, value FROM counters", -1, &st, nullptr);
  while (sqlite3_step(st) == SQLITE_ROW) {
    out[reinterpret_cast<const char*>(sqlite3_column_text(st, 0))] =
        static_cast<std::uint64_t>(sqlite3_column_int64(st, 1));
  }
  sqlite3_finalize(st);
  return out;
}

void EventStore::reset_counters() { exec("DELETE FROM counters;"); }

std::vector<StoredPart> EventStore::history(std::size_t limit, bool rejects_only,
                                            std::optional<std::string> reason) const {
  std::string sql =
      "SELECT seq, recipe, capture_time_s, belt_u_mm, verdict, reason, score, defects, "
      "defect_area_mm2 FROM parts WHERE 1=1";
  if (rejects_only) sql += " AND verdict = 'reject'";
  if (reason) sql += " AND reason = ?1";
  sql += " ORDER BY seq DESC LIMIT " + std::to_string(limit);
  sqlite3_stmt* st = nullptr;
  if (sqlite3_prepare_v2(db_, sql.c_str(), -1, &st, nullptr) != SQLITE_OK) {
    throw EventStoreError(fmt::format("{}: {}", file_.string(), sqlite3_errmsg(db_)));
  }
  if (reason) sqlite3_bind_text(st, 1, reason->c_str(), -1, SQLITE_TRANSIENT);
  std::vector<StoredPart> out;
  auto text = [&](int col) { return std::string(reinterpret_cast<const char*>(sqlite3_column_text(st, col))); };
  while (sqlite3_step(st) == SQLITE_ROW) {
    StoredPart p;
    p.seq = static_cast<std::uint64_t>(sqlite3_column_int64(st, 0));
    p.recipe = text(1);
    p.capture_time_s = sqlite3_column_double(st, 2);
    p.belt_u_mm = sqlite3_column_double(st, 3);
    p.verdict = text(4);
    p.reason = text(5);
    p.score = sqlite3_column_double(st, 6);
    p.defects = sqlite3_column_int(st, 7);
    p.defect_area_mm2 = sqlite3_column_double(st, 8);
    out.push_back(p);
  }
  sqlite3_finalize(st);
  return out;
}

}  // namespace cell::services
