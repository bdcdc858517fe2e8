#include "cell/services/event_store.hpp"

#include <fcntl.h>
#include <sqlite3.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <fstream>
#include <iterator>
#include <tuple>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "sqlite_statement.hpp"

namespace cell::services {

using detail::Statement;
namespace {

// Schema 2. Every query `cell events` makes is a range scan of one of the three indexes: time
// alone, or time within one reason or one recipe (a month of a busy line is millions of rows).
constexpr const char* kSchema = R"sql(
CREATE TABLE parts (
  seq INTEGER PRIMARY KEY,
  run INTEGER NOT NULL,
  batch INTEGER NOT NULL,
  loop_seq INTEGER NOT NULL,
  part_id INTEGER NOT NULL,
  time_ns INTEGER NOT NULL,
  shift TEXT NOT NULL,
  recipe TEXT NOT NULL,
  recipe_number INTEGER NOT NULL,
  recipe_version TEXT NOT NULL,
  method TEXT NOT NULL,
  verdict TEXT NOT NULL,
  reason TEXT NOT NULL,
  score REAL NOT NULL,
  angle_deg REAL NOT NULL,
  x_mm REAL NOT NULL,
  y_mm REAL NOT NULL,
  size_along_mm REAL NOT NULL,
  size_across_mm REAL NOT NULL,
  defects INTEGER NOT NULL,
  defect_area_mm2 REAL NOT NULL,
  defect_boxes TEXT NOT NULL,
  outline TEXT,
  capture_time_s REAL NOT NULL,
  belt_travel_mm REAL NOT NULL,
  belt_u_mm REAL NOT NULL,
  lead_u_mm REAL NOT NULL,
  processing_ms REAL NOT NULL,
  reject_scheduled INTEGER NOT NULL,
  fired_s REAL,
  fire_ok INTEGER,
  confirmed INTEGER,
  confirmed_s REAL,
  picture TEXT NOT NULL,
  clip TEXT NOT NULL
);
CREATE INDEX parts_by_time ON parts(time_ns);
CREATE INDEX parts_by_reason_time ON parts(reason, time_ns);
CREATE INDEX parts_by_recipe_time ON parts(recipe, time_ns);
CREATE TABLE events (
  id INTEGER PRIMARY KEY,
  time_ns INTEGER NOT NULL,
  run INTEGER NOT NULL,
  kind TEXT NOT NULL,
  who TEXT NOT NULL,
  detail TEXT NOT NULL,
  recipe TEXT NOT NULL,
  shift TEXT NOT NULL
);
CREATE INDEX events_by_time ON events(time_ns);
CREATE TABLE counters (
  scope TEXT NOT NULL,
  key TEXT NOT NULL,
  name TEXT NOT NULL,
  value INTEGER NOT NULL,
  PRIMARY KEY (scope, key, name)
) WITHOUT ROWID;
CREATE TABLE resets (
  id INTEGER PRIMARY KEY,
  time_ns INTEGER NOT NULL,
  who TEXT NOT NULL,
  why TEXT NOT NULL,
  after_seq INTEGER NOT NULL
);
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL) WITHOUT ROWID;
)sql";

constexpr const char* kInsertPart =
    "INSERT INTO parts(seq, run, batch, loop_seq, part_id, time_ns, shift, recipe, recipe_number, recipe_version, "
    "method, verdict, reason, score, angle_deg, x_mm, y_mm, size_along_mm, size_across_mm, defects, defect_area_mm2, "
    "defect_boxes, outline, capture_time_s, belt_travel_mm, belt_u_mm, lead_u_mm, processing_ms, reject_scheduled, "
    "fired_s, fire_ok, confirmed, confirmed_s, picture, clip) "
    "VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)";

std::int64_t wall_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::string boxes_json(const std::vector<DefectRecord>& defects) {
  nlohmann::json j = nlohmann::json::array();
  for (const DefectRecord& d : defects) j.push_back({d.box.x, d.box.y, d.box.width, d.box.height, d.area_mm2});
  return j.dump();
}

std::optional<std::string> outline_json(const std::optional<BoxPx>& b) {
  if (!b) return std::nullopt;
  return nlohmann::json{b->x, b->y, b->width, b->height}.dump();
}

}  // namespace

line::Reason reason_from(std::string_view name) {
  for (std::size_t i = 0; i < line::kReasonCount; ++i) {
    const auto r = static_cast<line::Reason>(i);
    if (name == line::to_string(r)) return r;
  }
  return line::Reason::not_inspected;
}

// One transaction's work: the statements, and the counter deltas summed until they are written
// (before a reset, and at the end).
class EventStore::Writer {
 public:
  explicit Writer(EventStore& s)
      : s_(s),
        insert_part_(s.db_, s.file_, kInsertPart),
        fired_(s.db_, s.file_,
               "UPDATE parts SET fired_s = ?, fire_ok = ? WHERE seq = ? AND fired_s IS NULL RETURNING shift, recipe"),
        confirmed_(s.db_, s.file_,
                   "UPDATE parts SET confirmed = ?, confirmed_s = ? WHERE seq = ? AND confirmed IS NULL "
                   "RETURNING shift, recipe"),
        insert_event_(s.db_, s.file_,
                      "INSERT INTO events(time_ns, run, kind, who, detail, recipe, shift) VALUES (?,?,?,?,?,?,?)"),
        bump_(s.db_, s.file_,
              "INSERT INTO counters(scope, key, name, value) VALUES (?,?,?,?) "
              "ON CONFLICT(scope, key, name) DO UPDATE SET value = value + excluded.value") {
    Statement last(s.db_, s.file_, "SELECT COALESCE(MAX(after_seq), 0) FROM resets");
    if (last.step("last reset")) reset_after_seq_ = last.u64(0);
  }

  void operator()(const PartRecord& p) {
    const PartEvent& e = p.event;
    insert_part_.reset()
        .bind(p.seq).bind(p.run).bind(static_cast<std::int64_t>(p.batch)).bind(e.sequence).bind(e.part_id)
        .bind(p.time_ns).bind(p.shift).bind(p.recipe).bind(p.recipe_number).bind(p.recipe_version).bind(p.method)
        .bind(e.verdict.accept ? "accept" : "reject").bind(line::to_string(e.verdict.reason))
        .bind(e.score).bind(e.angle_deg).bind(e.x_mm).bind(e.y_mm).bind(e.size_along_mm).bind(e.size_across_mm)
        .bind(e.defect_count).bind(e.defect_area_mm2).bind(boxes_json(p.defects)).bind(outline_json(p.outline))
        .bind(plc_io::s_from_ns(e.capture_time)).bind(e.travel_at_capture_mm).bind(e.belt_u_mm).bind(e.lead_u_mm)
        .bind(e.processing_ms).bind(e.reject_scheduled).bind(p.fired_s).bind(p.fire_ok).bind(p.confirmed)
        .bind(p.confirmed_s).bind(p.picture).bind(p.clip)
        .run("insert part");
    s_.next_seq_ = std::max(s_.next_seq_, p.seq + 1);
    const bool current = p.seq > reset_after_seq_;
    count(current, p.shift, p.recipe, "total");
    count(current, p.shift, p.recipe, e.verdict.accept ? "accepted" : "rejected");
    if (!e.verdict.accept) count(current, p.shift, p.recipe, std::string("rejected.") + line::to_string(e.verdict.reason));
  }

  void operator()(const PartUpdate& u) {
    Statement& st = u.kind == PartUpdate::Kind::fired ? fired_ : confirmed_;
    st.reset();
    if (u.kind == PartUpdate::Kind::fired) st.bind(u.at_s).bind(u.ok);
    else st.bind(u.ok).bind(u.ok ? std::optional(u.at_s) : std::nullopt);
    st.bind(u.seq);
    // Nothing to count when the part has no record (its batch failed) or was updated already.
    if (!st.step("update part")) return;
    const std::string shift = st.text(0), recipe = st.text(1);
    st.run("update part");
    const char* name = u.kind == PartUpdate::Kind::fired ? (u.ok ? "rejects_fired" : nullptr)
                       : u.ok                             ? "rejects_confirmed"
                                                          : "rejects_unconfirmed";
    if (name != nullptr) count(u.seq > reset_after_seq_, shift, recipe, name);
  }

  void operator()(const CellEvent& e) {
    insert_event_.reset()
        .bind(e.time_ns).bind(e.run).bind(e.kind).bind(e.who).bind(e.detail).bind(e.recipe).bind(e.shift)
        .run("insert event");
    // A fault counts where it happened, after any reset before it.
    if (e.kind == "fault") count(true, e.shift, e.recipe, "faults");
  }

  void operator()(const CounterReset& r) {
    flush();
    Statement last(s_.db_, s_.file_, "SELECT COALESCE(MAX(seq), 0) FROM parts");
    last.step("last part");
    reset_after_seq_ = last.u64(0);
    s_.exec("DELETE FROM counters WHERE scope != 'lifetime'");
    Statement insert(s_.db_, s_.file_, "INSERT INTO resets(time_ns, who, why, after_seq) VALUES (?,?,?,?)");
    insert.bind(r.time_ns).bind(r.who).bind(r.why).bind(reset_after_seq_).run("insert reset");
    (*this)(CellEvent{0, r.time_ns, r.run, "counter_reset", r.who, r.why, "", ""});
  }

  // The summed deltas into the counters table.
  void flush() {
    for (const auto& [k, v] : deltas_) {
      bump_.reset().bind(std::get<0>(k)).bind(std::get<1>(k)).bind(std::get<2>(k)).bind(v).run("bump counter");
    }
    deltas_.clear();
  }

 private:
  // A count for the lifetime, and for the shift and the recipe when it belongs to the counts since
  // the last reset (`current`: a part recorded before it went with the reset).
  void count(bool current, const std::string& shift, const std::string& recipe, const std::string& name) {
    ++deltas_[{"lifetime", "", name}];
    if (!current) return;
    if (!shift.empty()) ++deltas_[{"shift", shift, name}];
    if (!recipe.empty()) ++deltas_[{"recipe", recipe, name}];
  }

  EventStore& s_;
  Statement insert_part_, fired_, confirmed_, insert_event_, bump_;
  std::uint64_t reset_after_seq_ = 0;
  std::map<std::tuple<std::string, std::string, std::string>, std::int64_t> deltas_;
};

EventStore::EventStore(const std::filesystem::path& file, Access access) : file_(file) {
  const bool writing = access != Access::read_only;
  if (access == Access::cell) {
    // One cell per database: the record numbers are handed out by the writer in memory.
    lock_fd_ = ::open(file.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (lock_fd_ < 0)
      throw EventStoreError(fmt::format("{}: cannot open the event store: {}", file.string(), std::strerror(errno)));
    if (::flock(lock_fd_, LOCK_EX | LOCK_NB) != 0) {
      ::close(lock_fd_);
      lock_fd_ = -1;
      throw EventStoreError(fmt::format("{}: another cell is writing this event store", file.string()));
    }
  }
  const int flags = writing ? SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE : SQLITE_OPEN_READONLY;
  if (!writing && !std::filesystem::exists(file))
    throw EventStoreError(fmt::format("{}: no event store there", file.string()));
  if (sqlite3_open_v2(file.c_str(), &db_, flags, nullptr) != SQLITE_OK) {
    const std::string why = db_ ? sqlite3_errmsg(db_) : "out of memory";
    sqlite3_close(db_);
    db_ = nullptr;
    if (lock_fd_ >= 0) ::close(lock_fd_);
    throw EventStoreError(fmt::format("{}: cannot open the event store: {}", file.string(), why));
  }
  // Maintenance (a counter reset) may write while the cell does: each waits for the other.
  sqlite3_busy_timeout(db_, 5000);
  try {
    if (writing) {
      // WAL + FULL: a committed transaction survives a power cut (measured here: 100 SIGKILLs of
      // such a writer lost no acknowledged row).
      exec("PRAGMA journal_mode=WAL;");
      exec("PRAGMA synchronous=FULL;");
      open_schema();
    } else {
      Statement v(db_, file_, "PRAGMA user_version");
      const int version = v.step("schema version") ? v.i32(0) : 0;
      if (version != kSchemaVersion)
        throw EventStoreError(fmt::format("{}: schema {} (this cell reads {}): open it once with `cell run` or "
                                          "`cell counters --reset` to migrate it",
                                          file.string(), version, kSchemaVersion));
    }
    Statement seq(db_, file_, "SELECT COALESCE(MAX(seq), 0) FROM parts");
    if (seq.step("last record")) next_seq_ = seq.u64(0) + 1;
  } catch (...) {
    sqlite3_close(db_);
    if (lock_fd_ >= 0) ::close(lock_fd_);
    throw;
  }
}

EventStore::~EventStore() {
  sqlite3_close(db_);
  // Only now: closing any descriptor of the file drops the process's POSIX locks SQLite holds.
  if (lock_fd_ >= 0) ::close(lock_fd_);
}

void EventStore::exec(const char* sql) const {
  char* err = nullptr;
  if (sqlite3_exec(db_, sql, nullptr, nullptr, &err) != SQLITE_OK) {
    const std::string why = err ? err : sqlite3_errmsg(db_);
    sqlite3_free(err);
    throw EventStoreError(fmt::format("{}: {}", file_.string(), why));
  }
}

void EventStore::open_schema() {
  exec("BEGIN IMMEDIATE;");
  try {
    // Read and finalized first: a statement still open keeps its tables locked against the
    // migration's DROP TABLE.
    int version = 0;
    bool has_parts = false;
    {
      Statement v(db_, file_, "PRAGMA user_version");
      version = v.step("schema version") ? v.i32(0) : 0;
      Statement t(db_, file_, "SELECT COUNT(*) FROM sqlite_master WHERE type = 'table' AND name = 'parts'");
      has_parts = t.step("tables") && t.i32(0) > 0;
    }
    if (version > kSchemaVersion)
      throw EventStoreError(fmt::format("{}: schema {} was written by a newer cell (this one knows {})", file_.string(),
                                        version, kSchemaVersion));
    if (version == 0 && !has_parts) {
      exec(kSchema);
    } else if (version == 0) {
      migrate_from_1();
    }
    exec(fmt::format("PRAGMA user_version = {};", kSchemaVersion).c_str());
    exec("COMMIT;");
  } catch (...) {
    sqlite3_exec(db_, "ROLLBACK;", nullptr, nullptr, nullptr);
    throw;
  }
}

// Schema 1 (the first cell): parts with the verdict's figures and a UTC text time, and global
// counters. Every row is kept; the counters are recounted from the rows (lifetime and per recipe;
// schema 1 knew no shifts), and what its own counters said goes into the migration's event.
void EventStore::migrate_from_1() {
  std::string old_counters;
  {
    Statement c(db_, file_, "SELECT name, value FROM counters ORDER BY name");
    while (c.step("old counters")) old_counters += fmt::format("{}{}={}", old_counters.empty() ? "" : ", ", c.text(0), c.i64(1));
  }
  exec("DROP INDEX IF EXISTS parts_by_reason; ALTER TABLE parts RENAME TO parts_v1; "
       "ALTER TABLE counters RENAME TO counters_v1;");
  exec(kSchema);
  exec(R"sql(
INSERT INTO parts SELECT seq, 0, 0, seq, part_id,
  CAST(ROUND((julianday(recorded_at) - 2440587.5) * 86400000.0) AS INTEGER) * 1000000, '', recipe, 0, '', '',
  verdict, reason, score, angle_deg, x_mm, y_mm, size_along_mm, size_across_mm, defects, defect_area_mm2, '[]', NULL,
  capture_time_s, belt_travel_mm, belt_u_mm, belt_u_mm, 0, 0, NULL, NULL, NULL, NULL, '', ''
FROM parts_v1;
INSERT INTO counters(scope, key, name, value)
  SELECT 'lifetime', '', 'total', COUNT(*) FROM parts
  UNION ALL SELECT 'recipe', recipe, 'total', COUNT(*) FROM parts GROUP BY recipe
  UNION ALL SELECT 'lifetime', '', CASE verdict WHEN 'accept' THEN 'accepted' ELSE 'rejected' END, COUNT(*)
    FROM parts GROUP BY verdict
  UNION ALL SELECT 'recipe', recipe, CASE verdict WHEN 'accept' THEN 'accepted' ELSE 'rejected' END, COUNT(*)
    FROM parts GROUP BY recipe, verdict
  UNION ALL SELECT 'lifetime', '', 'rejected.' || reason, COUNT(*) FROM parts WHERE verdict = 'reject' GROUP BY reason
  UNION ALL SELECT 'recipe', recipe, 'rejected.' || reason, COUNT(*) FROM parts WHERE verdict = 'reject'
    GROUP BY recipe, reason;
DROP TABLE parts_v1;
DROP TABLE counters_v1;
)sql");
  Statement n(db_, file_, "SELECT COUNT(*) FROM parts");
  n.step("migrated parts");
  Statement ev(db_, file_, "INSERT INTO events(time_ns, run, kind, who, detail, recipe, shift) VALUES (?,0,?,'',?,'','')");
  ev.bind(wall_now_ns()).bind("schema_migrated")
      .bind(fmt::format("schema 1 to {}: {} part records kept, counters recounted from them (schema 1's counters: {})",
                        kSchemaVersion, n.i64(0), old_counters.empty() ? "none" : old_counters))
      .run("migration event");
}

void EventStore::write(std::span<const StoreEntry> entries) {
  const std::uint64_t next_before = next_seq_;
  exec("BEGIN IMMEDIATE;");
  try {
    Writer w(*this);
    for (const StoreEntry& e : entries) std::visit(w, e);
    w.flush();
    // A failed COMMIT (e.g. fsync) is fatal for this batch: it is never retried silently.
    exec("COMMIT;");
  } catch (...) {
    sqlite3_exec(db_, "ROLLBACK;", nullptr, nullptr, nullptr);
    next_seq_ = std::max(next_before, next_seq_);  // numbers handed out stay used: gaps, never reuse
    throw;
  }
}

std::uint64_t EventStore::next_seq() const { return next_seq_; }

std::uint64_t EventStore::next_run() const {
  Statement st(db_, file_, "SELECT COALESCE(MAX(run), 0) + 1 FROM events");
  return st.step("next run") ? st.u64(0) : 1;
}

std::optional<std::string> EventStore::meta(const std::string& key) const {
  Statement st(db_, file_, "SELECT value FROM meta WHERE key = ?");
  st.bind(key);
  if (!st.step("meta")) return std::nullopt;
  return st.text(0);
}

void EventStore::set_meta(const std::string& key, const std::string& value) {
  Statement st(db_, file_, "INSERT INTO meta(key, value) VALUES (?, ?) ON CONFLICT(key) DO UPDATE SET value = excluded.value");
  st.bind(key).bind(value).run("meta");
}

void EventStore::set_max_pages(std::uint64_t pages) {
  exec(fmt::format("PRAGMA max_page_count = {};", pages).c_str());
}

std::string EventStore::integrity_check() const {
  Statement st(db_, file_, "PRAGMA integrity_check");
  std::string out;
  while (st.step("integrity check")) out += (out.empty() ? "" : "; ") + st.text(0);
  return out;
}

namespace {

// FNV-1a over files' names and contents, in the order given.
std::string digest_of(const std::vector<std::filesystem::path>& files) {
  std::uint64_t h = 1469598103934665603ull;
  auto eat = [&h](unsigned char c) { h = (h ^ c) * 1099511628211ull; };
  for (const auto& f : files) {
    for (const char c : f.filename().string()) eat(static_cast<unsigned char>(c));
    std::ifstream in(f, std::ios::binary);
    for (std::istreambuf_iterator<char> it(in), end; it != end; ++it) eat(static_cast<unsigned char>(*it));
  }
  return fmt::format("{:012x}", h >> 16);
}

}  // namespace

std::string recipe_version_of(const std::filesystem::path& folder) {
  std::vector<std::filesystem::path> files;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(folder, ec))
    if (entry.is_regular_file() && entry.path().extension() != ".md") files.push_back(entry.path());
  std::sort(files.begin(), files.end());
  return files.empty() ? std::string() : digest_of(files);
}

std::string file_version_of(const std::filesystem::path& file) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec)) return "missing";
  return digest_of({file});
}

}  // namespace cell::services
