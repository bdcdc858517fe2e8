// The event store's reads: what `cell events`, `cell show` and `cell counters` print.
#include <sqlite3.h>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cell/services/event_store.hpp"
#include "sqlite_statement.hpp"

namespace cell::services {

using detail::Statement;
namespace {

constexpr const char* kPartColumns =
    "seq, run, batch, loop_seq, part_id, time_ns, shift, recipe, recipe_number, recipe_version, method, verdict, "
    "reason, score, angle_deg, x_mm, y_mm, size_along_mm, size_across_mm, defects, defect_area_mm2, defect_boxes, "
    "outline, capture_time_s, belt_travel_mm, belt_u_mm, lead_u_mm, processing_ms, reject_scheduled, fired_s, "
    "fire_ok, confirmed, confirmed_s, picture, clip";

std::optional<BoxPx> box_from(const std::string& json) {
  const auto j = nlohmann::json::parse(json, nullptr, false);
  if (!j.is_array() || j.size() < 4) return std::nullopt;
  return BoxPx{j[0].get<double>(), j[1].get<double>(), j[2].get<double>(), j[3].get<double>()};
}

PartRecord read_part(const Statement& st) {
  PartRecord p;
  int c = 0;
  p.seq = st.u64(c++);
  p.run = st.u64(c++);
  p.batch = static_cast<std::uint32_t>(st.i64(c++));
  p.event.sequence = st.u64(c++);
  p.event.part_id = st.u64(c++);
  p.time_ns = st.i64(c++);
  p.shift = st.text(c++);
  p.recipe = st.text(c++);
  p.recipe_number = st.i32(c++);
  p.recipe_version = st.text(c++);
  p.method = st.text(c++);
  p.event.verdict.accept = st.text(c++) == "accept";
  p.event.verdict.reason = reason_from(st.text(c++));
  p.event.score = st.f64(c++);
  p.event.angle_deg = st.f64(c++);
  p.event.x_mm = st.f64(c++);
  p.event.y_mm = st.f64(c++);
  p.event.size_along_mm = st.f64(c++);
  p.event.size_across_mm = st.f64(c++);
  p.event.defect_count = st.i32(c++);
  p.event.defect_area_mm2 = st.f64(c++);
  const auto boxes = nlohmann::json::parse(st.text(c++), nullptr, false);
  if (boxes.is_array()) {
    for (const auto& b : boxes)
      if (b.is_array() && b.size() >= 5)
        p.defects.push_back({{b[0].get<double>(), b[1].get<double>(), b[2].get<double>(), b[3].get<double>()},
                             b[4].get<double>()});
  }
  if (!st.null(c)) p.outline = box_from(st.text(c));
  ++c;
  p.event.capture_time = plc_io::ns_from_s(st.f64(c++));
  p.event.travel_at_capture_mm = st.f64(c++);
  p.event.belt_u_mm = st.f64(c++);
  p.event.lead_u_mm = st.f64(c++);
  p.event.processing_ms = st.f64(c++);
  p.event.reject_scheduled = st.i32(c++) != 0;
  p.fired_s = st.opt_f64(c++);
  p.fire_ok = st.opt_bool(c++);
  p.confirmed = st.opt_bool(c++);
  p.confirmed_s = st.opt_f64(c++);
  p.picture = st.text(c++);
  p.clip = st.text(c++);
  return p;
}

CellEvent read_event(const Statement& st) {
  CellEvent e;
  e.id = st.u64(0);
  e.time_ns = st.i64(1);
  e.run = st.u64(2);
  e.kind = st.text(3);
  e.who = st.text(4);
  e.detail = st.text(5);
  e.recipe = st.text(6);
  e.shift = st.text(7);
  return e;
}

// " AND column op ?" for each given bound, and the values in the same order.
struct Where {
  std::string sql = " WHERE 1 = 1";
  std::vector<std::variant<std::int64_t, std::string>> values;
  template <class T>
  void add(const char* clause, const std::optional<T>& v) {
    if (!v) return;
    sql += clause;
    values.emplace_back(*v);
  }
  void bind(Statement& st) const {
    for (const auto& v : values) std::visit([&st](const auto& x) { st.bind(x); }, v);
  }
};

}  // namespace

std::vector<PartRecord> EventStore::parts(const PartQuery& q) const {
  Where w;
  w.add(" AND time_ns >= ?", q.since_ns);
  w.add(" AND time_ns < ?", q.until_ns);
  // An accept is reason `none`: the (reason, time) index serves a verdict too. The verdict is
  // still asked for: a reason with the other verdict finds nothing.
  std::optional<std::string> reason = q.reason;
  if (!reason && q.accepted && *q.accepted) reason = "none";
  w.add(" AND reason = ?", reason);
  w.add(" AND recipe = ?", q.recipe);
  if (q.accepted) w.sql += *q.accepted ? " AND verdict = 'accept'" : " AND verdict = 'reject'";
  const std::string order = q.oldest_first ? "ASC" : "DESC";
  const std::string sql = fmt::format("SELECT {} FROM parts{} ORDER BY time_ns {}, seq {} LIMIT ?", kPartColumns, w.sql,
                                      order, order);
  Statement st(db_, file_, sql.c_str());
  w.bind(st);
  st.bind(static_cast<std::int64_t>(q.limit));
  std::vector<PartRecord> out;
  while (st.step("parts")) out.push_back(read_part(st));
  return out;
}

std::optional<PartRecord> EventStore::part(std::uint64_t seq) const {
  Statement st(db_, file_, fmt::format("SELECT {} FROM parts WHERE seq = ?", kPartColumns).c_str());
  st.bind(seq);
  if (!st.step("part")) return std::nullopt;
  return read_part(st);
}

std::vector<CellEvent> EventStore::events(const EventQuery& q) const {
  Where w;
  w.add(" AND time_ns >= ?", q.since_ns);
  w.add(" AND time_ns < ?", q.until_ns);
  w.add(" AND kind = ?", q.kind);
  const std::string sql =
      "SELECT id, time_ns, run, kind, who, detail, recipe, shift FROM events" + w.sql + " ORDER BY time_ns DESC, id DESC LIMIT ?";
  Statement st(db_, file_, sql.c_str());
  w.bind(st);
  st.bind(static_cast<std::int64_t>(q.limit));
  std::vector<CellEvent> out;
  while (st.step("events")) out.push_back(read_event(st));
  return out;
}

std::vector<CounterSet> EventStore::counters(std::optional<std::string> scope) const {
  Where w;
  w.add(" AND scope = ?", scope);
  // Lifetime first, then shifts newest first, then recipes by name.
  const std::string sql = "SELECT scope, key, name, value FROM counters" + w.sql +
                          " ORDER BY CASE scope WHEN 'lifetime' THEN 0 WHEN 'shift' THEN 1 ELSE 2 END, "
                          "CASE scope WHEN 'shift' THEN key END DESC, key";
  Statement st(db_, file_, sql.c_str());
  w.bind(st);
  std::vector<CounterSet> out;
  while (st.step("counters")) {
    if (out.empty() || out.back().scope != st.text(0) || out.back().key != st.text(1)) {
      CounterSet s{st.text(0), st.text(1), {}};
      for (const auto name : kCounterNames) s.values[std::string(name)] = 0;
      out.push_back(std::move(s));
    }
    out.back().values[st.text(2)] = st.u64(3);
  }
  if (out.empty() && (!scope || *scope == "lifetime")) {
    CounterSet s{"lifetime", "", {}};
    for (const auto name : kCounterNames) s.values[std::string(name)] = 0;
    out.push_back(std::move(s));
  }
  return out;
}

std::vector<StoredReset> EventStore::resets() const {
  Statement st(db_, file_, "SELECT time_ns, who, why, after_seq FROM resets ORDER BY id");
  std::vector<StoredReset> out;
  while (st.step("resets")) out.push_back({st.i64(0), st.text(1), st.text(2), st.u64(3)});
  return out;
}

}  // namespace cell::services
