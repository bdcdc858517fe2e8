#pragma once
// A prepared SQLite statement that finalizes itself, with the binds and reads the event store
// uses. Errors name the database file and the statement's purpose.
#include <sqlite3.h>

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

#include <fmt/format.h>

#include "cell/services/event_store.hpp"

namespace cell::services::detail {

class Statement {
 public:
  Statement(sqlite3* db, const std::filesystem::path& file, const char* sql) : db_(db), file_(file) {
    if (sqlite3_prepare_v2(db, sql, -1, &st_, nullptr) != SQLITE_OK)
      throw EventStoreError(fmt::format("{}: {}: {}", file.string(), sqlite3_errmsg(db), sql));
  }
  ~Statement() { sqlite3_finalize(st_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  Statement& reset() {
    sqlite3_reset(st_);
    sqlite3_clear_bindings(st_);
    next_ = 1;
    return *this;
  }
  Statement& bind(std::int64_t v) { return check(sqlite3_bind_int64(st_, next_++, v)); }
  Statement& bind(std::uint64_t v) { return bind(static_cast<std::int64_t>(v)); }
  Statement& bind(int v) { return check(sqlite3_bind_int(st_, next_++, v)); }
  Statement& bind(double v) { return check(sqlite3_bind_double(st_, next_++, v)); }
  Statement& bind(const std::string& v) {
    return check(sqlite3_bind_text(st_, next_++, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT));
  }
  Statement& bind(const char* v) { return check(sqlite3_bind_text(st_, next_++, v, -1, SQLITE_TRANSIENT)); }
  template <class T>
  Statement& bind(const std::optional<T>& v) {
    if (v) return bind(*v);
    return check(sqlite3_bind_null(st_, next_++));
  }
  Statement& bind(bool v) { return bind(v ? 1 : 0); }

  // true: a row is there to read; false: done. Throws on an error, naming `what`.
  bool step(const char* what) {
    const int rc = sqlite3_step(st_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    throw EventStoreError(fmt::format("{}: {}: {}", file_.string(), what, sqlite3_errmsg(db_)));
  }
  void run(const char* what) {
    while (step(what)) {
    }
  }

  std::int64_t i64(int col) const { return sqlite3_column_int64(st_, col); }
  std::uint64_t u64(int col) const { return static_cast<std::uint64_t>(i64(col)); }
  int i32(int col) const { return sqlite3_column_int(st_, col); }
  double f64(int col) const { return sqlite3_column_double(st_, col); }
  bool null(int col) const { return sqlite3_column_type(st_, col) == SQLITE_NULL; }
  std::string text(int col) const {
    const auto* p = reinterpret_cast<const char*>(sqlite3_column_text(st_, col));
    return p ? std::string(p, static_cast<std::size_t>(sqlite3_column_bytes(st_, col))) : std::string();
  }
  std::optional<double> opt_f64(int col) const { return null(col) ? std::nullopt : std::optional(f64(col)); }
  std::optional<bool> opt_bool(int col) const { return null(col) ? std::nullopt : std::optional(i32(col) != 0); }

 private:
  Statement& check(int rc) {
    if (rc != SQLITE_OK) throw EventStoreError(fmt::format("{}: bind: {}", file_.string(), sqlite3_errmsg(db_)));
    return *this;
  }
  sqlite3* db_;
  const std::filesystem::path& file_;
  sqlite3_stmt* st_ = nullptr;
  int next_ = 1;
};

}  // namespace cell::services::detail
