// Records over the event store's SQLite database as main keeps it (cell/services/event_store.cpp:
// the `parts` table, one row per verdict with its recorded_at wall time), read on a connection of
// its own.
#include <fcntl.h>
#include <sqlite3.h>
#include <unistd.h>

#include <cmath>
#include <ctime>
#include <fstream>
#include <map>
#include <mutex>
#include <stdexcept>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cell/services/records_view.hpp"

namespace cell::services {
namespace {

// recorded_at (UTC, ISO 8601 with ms) as seconds since the epoch.
constexpr const char* kTime = "((julianday(recorded_at) - 2440587.5) * 86400.0)";

long machine_offset_s(double unix_s) {
  const auto t = static_cast<std::time_t>(std::floor(unix_s));
  std::tm local{};
  localtime_r(&t, &local);
  return local.tm_gmtoff;
}

class Statement {
 public:
  Statement(sqlite3* db, const std::string& sql) {
    if (sqlite3_prepare_v2(db, sql.c_str(), -1, &st_, nullptr) != SQLITE_OK)
      throw std::runtime_error(fmt::format("records: {}: {}", sqlite3_errmsg(db), sql));
  }
  ~Statement() { sqlite3_finalize(st_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  bool step() { return sqlite3_step(st_) == SQLITE_ROW; }
  void bind(int i, double v) { sqlite3_bind_double(st_, i, v); }
  void bind(int i, const std::string& v) { sqlite3_bind_text(st_, i, v.c_str(), -1, SQLITE_TRANSIENT); }
  double real(int c) const { return sqlite3_column_double(st_, c); }
  std::uint64_t count(int c) const { return static_cast<std::uint64_t>(sqlite3_column_int64(st_, c)); }
  std::string text(int c) const {
    const auto* p = sqlite3_column_text(st_, c);
    return p ? reinterpret_cast<const char*>(p) : "";
  }

 private:
  sqlite3_stmt* st_ = nullptr;
};

// The WHERE clause of a range and the optional filters; parameters bound in this order.
struct Filter {
  std::string where = " WHERE 1=1";
  std::vector<double> numbers;
  std::vector<std::string> texts;
  void bind(Statement& st) const {
    int i = 1;
    for (double v : numbers) st.bind(i++, v);
    for (const auto& v : texts) st.bind(i++, v);
  }
};

Filter filter_of(const TimeRange& r, const EventQuery* q = nullptr) {
  Filter f;
  if (r.from_unix_s) {
    f.where += fmt::format(" AND {} >= ?", kTime);
    f.numbers.push_back(*r.from_unix_s);
  }
  if (r.to_unix_s) {
    f.where += fmt::format(" AND {} < ?", kTime);
    f.numbers.push_back(*r.to_unix_s);
  }
  if (q != nullptr) {
    for (const auto& [column, value] : {std::pair{"reason", &q->reason}, std::pair{"recipe", &q->recipe},
                                        std::pair{"verdict", &q->verdict}}) {
      if (!*value) continue;
      f.where += fmt::format(" AND {} = ?", column);
      f.texts.push_back(**value);
    }
  }
  return f;
}

class SqliteRecords final : public Records {
 public:
  SqliteRecords(std::filesystem::path db, std::filesystem::path changes,
                std::function<std::optional<std::vector<unsigned char>>(std::uint64_t)> pictures)
      : file_(std::move(db)), changes_file_(std::move(changes)), pictures_(std::move(pictures)) {
    if (sqlite3_open_v2(file_.c_str(), &db_, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
      const std::string why = db_ ? sqlite3_errmsg(db_) : "out of memory";
      sqlite3_close(db_);
      throw std::runtime_error(fmt::format("{}: cannot read the records: {}", file_.string(), why));
    }
    sqlite3_busy_timeout(db_, 2000);
    load_changes();
  }
  ~SqliteRecords() override { sqlite3_close(db_); }

  std::vector<CounterRow> counters(Grouping by, const TimeRange& range, const ShiftPlan& plan) const override {
    std::lock_guard lock(mutex_);
    const Filter f = filter_of(range);
    // Shifts are folded from minutes: a shift starts on a whole minute.
    const std::string key = by == Grouping::recipe ? "recipe" : by == Grouping::reason ? "reason"
                            : fmt::format("CAST(floor({} / 60) AS INTEGER)", kTime);
    Statement st(db_, fmt::format("SELECT {0}, COUNT(*), SUM(verdict = 'accept'), SUM(verdict = 'reject'), MIN({1}) "
                                  "FROM parts{2} GROUP BY {0} ORDER BY MIN({1})", key, kTime, f.where));
    f.bind(st);
    std::vector<CounterRow> rows;
    std::map<std::string, std::size_t> index;
    while (st.step()) {
      const std::string k = by == Grouping::shift ? shift_of(st.real(0) * 60.0, plan, machine_offset_s).label : st.text(0);
      auto [it, fresh] = index.try_emplace(k, rows.size());
      if (fresh) rows.push_back({k, 0, 0, 0, st.real(4)});
      CounterRow& r = rows[it->second];
      r.parts += st.count(1);
      r.accepted += st.count(2);
      r.rejected += st.count(3);
    }
    return rows;
  }

  std::vector<RateBucket> reject_rate(const TimeRange& range, double bucket_s) const override {
    std::lock_guard lock(mutex_);
    const Filter f = filter_of(range);
    Statement st(db_, fmt::format("SELECT CAST(floor({0} / {1}) AS INTEGER) AS b, COUNT(*), SUM(verdict = 'reject') "
                                  "FROM parts{2} GROUP BY b ORDER BY b", kTime, bucket_s, f.where));
    f.bind(st);
    std::vector<RateBucket> out;
    while (st.step()) out.push_back({st.real(0) * bucket_s, st.count(1), st.count(2)});
    return out;
  }

  std::vector<EventRow> search(const EventQuery& q) const override {
    std::lock_guard lock(mutex_);
    const Filter f = filter_of(q.range, &q);
    Statement st(db_, fmt::format("SELECT seq, recipe, {}, verdict, reason, score, defects, defect_area_mm2, "
                                  "size_along_mm, size_across_mm FROM parts{} ORDER BY seq DESC LIMIT {}",
                                  kTime, f.where, q.limit));
    f.bind(st);
    std::vector<EventRow> out;
    while (st.step()) {
      EventRow e;
      e.seq = st.count(0);
      e.recipe = st.text(1);
      e.time_unix_s = st.real(2);
      e.verdict = st.text(3);
      e.reason = st.text(4);
      e.score = st.real(5);
      e.defects = static_cast<int>(st.count(6));
      e.defect_area_mm2 = st.real(7);
      e.size_along_mm = st.real(8);
      e.size_across_mm = st.real(9);
      out.push_back(std::move(e));
    }
    return out;
  }

  std::optional<std::vector<unsigned char>> picture(std::uint64_t seq) const override {
    return pictures_ ? pictures_(seq) : std::nullopt;
  }

  void record_change(const ChangeRecord& c) override {
    std::lock_guard lock(mutex_);
    changes_.push_back(c);
    if (changes_.size() > kChangesKept) changes_.erase(changes_.begin());
    if (changes_file_.empty()) return;
    const std::string line = nlohmann::json{{"time_unix_s", c.time_unix_s}, {"who", c.who}, {"what", c.what},
                                            {"detail", c.detail}, {"done", c.done}}.dump() + "\n";
    // Appended and synced: the change is on disk before its answer goes out.
    const int fd = ::open(changes_file_.c_str(), O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC, 0640);
    if (fd < 0) throw std::runtime_error(fmt::format("{}: cannot log the change", changes_file_.string()));
    const bool ok = ::write(fd, line.data(), line.size()) == static_cast<ssize_t>(line.size()) && ::fsync(fd) == 0;
    ::close(fd);
    if (!ok) throw std::runtime_error(fmt::format("{}: cannot log the change", changes_file_.string()));
  }

  std::vector<ChangeRecord> changes(std::size_t limit) const override {
    std::lock_guard lock(mutex_);
    std::vector<ChangeRecord> out(changes_.rbegin(), changes_.rend());
    if (out.size() > limit) out.resize(limit);
    return out;
  }

 private:
  static constexpr std::size_t kChangesKept = 500;

  void load_changes() {
    std::ifstream in(changes_file_);
    for (std::string line; std::getline(in, line);) {
      const auto j = nlohmann::json::parse(line, nullptr, false);
      if (j.is_discarded() || !j.is_object()) continue;  // a line cut by a crash
      changes_.push_back({j.value("time_unix_s", 0.0), j.value("who", ""), j.value("what", ""), j.value("detail", ""),
                          j.value("done", false)});
      if (changes_.size() > kChangesKept) changes_.erase(changes_.begin());
    }
  }

  std::filesystem::path file_, changes_file_;
  std::function<std::optional<std::vector<unsigned char>>(std::uint64_t)> pictures_;
  sqlite3* db_ = nullptr;
  mutable std::mutex mutex_;
  std::vector<ChangeRecord> changes_;
};

}  // namespace

std::optional<int> parse_shift_start(const std::string& text) {
  int h = 0, m = 0;
  char tail = 0;
  if (text.size() != 5 || std::sscanf(text.c_str(), "%2d:%2d%c", &h, &m, &tail) != 2 || text[2] != ':') return std::nullopt;
  if (h < 0 || h > 23 || m < 0 || m > 59) return std::nullopt;
  return h * 60 + m;
}

ShiftOf shift_of(double unix_s, const ShiftPlan& plan, const std::function<long(double)>& local_offset_s) {
  const long offset = local_offset_s ? local_offset_s(unix_s) : machine_offset_s(unix_s);
  const double local = unix_s + static_cast<double>(offset);
  double day = std::floor(local / 86400.0);
  const double minute = (local - day * 86400.0) / 60.0;
  // The last shift started at or before this minute; before the day's first, yesterday's last.
  std::size_t index = plan.start_minutes.size() - 1;
  bool yesterday = true;
  for (std::size_t i = 0; i < plan.start_minutes.size(); ++i) {
    if (plan.start_minutes[i] <= minute) {
      index = i;
      yesterday = false;
    }
  }
  if (yesterday) day -= 1;
  const int start = plan.start_minutes[index];
  const auto day_t = static_cast<std::time_t>(day * 86400.0);
  std::tm d{};
  gmtime_r(&day_t, &d);
  ShiftOf s;
  s.label = fmt::format("{:04}-{:02}-{:02} shift {} ({:02}:{:02})", d.tm_year + 1900, d.tm_mon + 1, d.tm_mday, index + 1,
                        start / 60, start % 60);
  s.start_unix_s = day * 86400.0 + start * 60.0 - static_cast<double>(offset);
  return s;
}

std::optional<Grouping> grouping_from(const std::string& name) {
  if (name == "shift") return Grouping::shift;
  if (name == "recipe") return Grouping::recipe;
  if (name == "reason") return Grouping::reason;
  return std::nullopt;
}

std::unique_ptr<Records> open_sqlite_records(
    const std::filesystem::path& db, const std::filesystem::path& changes_file,
    std::function<std::optional<std::vector<unsigned char>>(std::uint64_t)> pictures) {
  return std::make_unique<SqliteRecords>(db, changes_file, std::move(pictures));
}

}  // namespace cell::services
