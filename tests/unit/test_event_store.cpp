// The event store: records, counters by scope, resets, the reject's later facts, the queries
// against a brute-force filter of what was written, and the migration from the first schema.
#include <doctest/doctest.h>

#include <sqlite3.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <random>

#include "cell/services/event_store.hpp"

using namespace cell::services;
using cell::line::Reason;

namespace {

std::filesystem::path temp_db(const std::string& name) {
  auto dir = std::filesystem::temp_directory_path() / ("cell-test-store-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  auto p = dir / name;
  for (const char* suffix : {"", "-wal", "-shm"}) std::filesystem::remove(p.string() + suffix);
  return p;
}

PartRecord part(std::uint64_t seq, bool accept, Reason reason, std::string recipe = "gear20",
                std::string shift = "2024-05-01 06:00", std::int64_t time_ns = 0) {
  PartRecord p;
  p.seq = seq;
  p.run = 1;
  p.time_ns = time_ns ? time_ns : static_cast<std::int64_t>(seq) * 1'000'000'000;
  p.shift = std::move(shift);
  p.recipe = std::move(recipe);
  p.event.sequence = seq;
  p.event.part_id = seq;
  p.event.verdict = {accept, reason};
  p.event.score = accept ? 0.97 : 0.41;
  p.event.reject_scheduled = !accept;
  return p;
}

std::uint64_t count(const EventStore& s, const std::string& scope, const std::string& key, const std::string& name) {
  for (const CounterSet& c : s.counters(scope))
    if (c.key == key) return c.values.at(name);
  return 0;
}

void exec(sqlite3* db, const char* sql) {
  char* err = nullptr;
  const int rc = sqlite3_exec(db, sql, nullptr, nullptr, &err);
  INFO(sql << ": " << (err ? err : ""));
  sqlite3_free(err);
  REQUIRE(rc == SQLITE_OK);
}

}  // namespace

TEST_CASE("records and their counters survive reopening, and the record numbers continue") {
  const auto db = temp_db("reopen.db");
  {
    EventStore s(db, EventStore::Access::cell);
    CHECK(s.next_seq() == 1);
    s.write(std::vector<StoreEntry>{part(1, true, Reason::none), part(2, false, Reason::defect),
                                    part(3, false, Reason::not_inspected, "can330")});
  }
  EventStore s(db, EventStore::Access::cell);
  CHECK(s.next_seq() == 4);
  CHECK(count(s, "lifetime", "", "total") == 3);
  CHECK(count(s, "lifetime", "", "accepted") == 1);
  CHECK(count(s, "lifetime", "", "rejected") == 2);
  CHECK(count(s, "lifetime", "", "rejected.defect") == 1);
  CHECK(count(s, "lifetime", "", "rejected.not_inspected") == 1);
  CHECK(count(s, "recipe", "gear20", "total") == 2);
  CHECK(count(s, "recipe", "can330", "rejected.not_inspected") == 1);
  CHECK(count(s, "shift", "2024-05-01 06:00", "total") == 3);
  const auto p = s.part(2);
  REQUIRE(p);
  CHECK(p->event.verdict.reason == Reason::defect);
  CHECK(p->event.score == doctest::Approx(0.41));
  CHECK(s.integrity_check() == "ok");
}

TEST_CASE("a record keeps every field it was written with") {
  const auto db = temp_db("fields.db");
  EventStore s(db, EventStore::Access::cell);
  PartRecord p = part(1, false, Reason::defect);
  p.batch = 3;
  p.recipe_number = 2;
  p.recipe_version = "0123456789ab";
  p.method = "ncc";
  p.event.angle_deg = -12.5;
  p.event.x_mm = 4.25;
  p.event.y_mm = -3.5;
  p.event.size_along_mm = 20.1;
  p.event.size_across_mm = 19.9;
  p.event.defect_count = 2;
  p.event.defect_area_mm2 = 7.5;
  p.event.capture_time = plc_io::ns_from_ms(1234.5);
  p.event.travel_at_capture_mm = 49.5;
  p.event.belt_u_mm = -45.25;
  p.event.lead_u_mm = -35.0;
  p.event.processing_ms = 0.75;
  p.defects = {{{10, 20, 5, 6}, 3.0}, {{30, 40, 7, 8}, 4.5}};
  p.outline = BoxPx{1.5, 2.5, 60, 61};
  p.picture = "pics/r-1.jpg";
  p.clip = "pics/c-1.mjpeg";
  s.write(std::vector<StoreEntry>{p});
  const auto r = s.part(1);
  REQUIRE(r);
  CHECK(r->batch == 3);
  CHECK(r->recipe_number == 2);
  CHECK(r->recipe_version == "0123456789ab");
  CHECK(r->method == "ncc");
  CHECK(r->event.angle_deg == -12.5);
  CHECK(r->event.x_mm == 4.25);
  CHECK(r->event.y_mm == -3.5);
  CHECK(r->event.size_along_mm == 20.1);
  CHECK(r->event.defect_count == 2);
  CHECK(r->event.defect_area_mm2 == 7.5);
  CHECK(r->event.capture_time == p.event.capture_time);
  CHECK(r->event.travel_at_capture_mm == 49.5);
  CHECK(r->event.belt_u_mm == -45.25);
  CHECK(r->event.lead_u_mm == -35.0);
  CHECK(r->event.reject_scheduled);
  REQUIRE(r->defects.size() == 2);
  CHECK(r->defects[1].box.x == 30);
  CHECK(r->defects[1].box.height == 8);
  CHECK(r->defects[1].area_mm2 == 4.5);
  REQUIRE(r->outline);
  CHECK(r->outline->width == 60);
  CHECK(r->picture == "pics/r-1.jpg");
  CHECK(r->clip == "pics/c-1.mjpeg");
  CHECK_FALSE(r->fired_s);
  CHECK_FALSE(r->confirmed);
}

TEST_CASE("a reject's pulse and confirmation update its record and count once") {
  const auto db = temp_db("updates.db");
  EventStore s(db, EventStore::Access::cell);
  s.write(std::vector<StoreEntry>{part(1, false, Reason::defect), part(2, false, Reason::size)});
  s.write(std::vector<StoreEntry>{PartUpdate{1, PartUpdate::Kind::fired, 2.5, true},
                                  PartUpdate{1, PartUpdate::Kind::confirmation, 2.52, true},
                                  PartUpdate{2, PartUpdate::Kind::fired, 3.0, true},
                                  PartUpdate{2, PartUpdate::Kind::confirmation, 3.0, false},
                                  // A repeat and a part with no record change nothing.
                                  PartUpdate{1, PartUpdate::Kind::fired, 9.0, true},
                                  PartUpdate{77, PartUpdate::Kind::fired, 9.0, true}});
  const auto p1 = s.part(1), p2 = s.part(2);
  REQUIRE(p1->fired_s);
  CHECK(*p1->fired_s == 2.5);
  CHECK(*p1->confirmed);
  CHECK(*p1->confirmed_s == 2.52);
  CHECK_FALSE(*p2->confirmed);
  CHECK_FALSE(p2->confirmed_s);
  CHECK(count(s, "lifetime", "", "rejects_fired") == 2);
  CHECK(count(s, "lifetime", "", "rejects_confirmed") == 1);
  CHECK(count(s, "lifetime", "", "rejects_unconfirmed") == 1);
  CHECK(count(s, "recipe", "gear20", "rejects_fired") == 2);
}

TEST_CASE("a reset zeroes the shift and recipe counters, never the lifetime ones, and says who and why") {
  const auto db = temp_db("reset.db");
  EventStore s(db, EventStore::Access::cell);
  s.write(std::vector<StoreEntry>{part(1, false, Reason::defect), part(2, true, Reason::none),
                                  CellEvent{0, 5, 1, "fault", "", "camera", "gear20", "2024-05-01 06:00"}});
  CHECK(count(s, "recipe", "gear20", "faults") == 1);
  {
    // Maintenance resets beside the running cell.
    EventStore m(db, EventStore::Access::maintenance);
    m.write(std::vector<StoreEntry>{CounterReset{10, 0, "alice", "new shift lead"}});
  }
  CHECK(count(s, "recipe", "gear20", "total") == 0);
  CHECK(count(s, "lifetime", "", "total") == 2);
  CHECK(count(s, "lifetime", "", "faults") == 1);
  const auto resets = s.resets();
  REQUIRE(resets.size() == 1);
  CHECK(resets[0].who == "alice");
  CHECK(resets[0].why == "new shift lead");
  CHECK(resets[0].after_seq == 2);
  EventQuery q;
  q.kind = "counter_reset";
  REQUIRE(s.events(q).size() == 1);
  CHECK(s.events(q)[0].who == "alice");
  // Parts after it count again; a pulse for a part from before it counts in the lifetime only.
  s.write(std::vector<StoreEntry>{part(3, false, Reason::low_score), PartUpdate{1, PartUpdate::Kind::fired, 1, true}});
  CHECK(count(s, "recipe", "gear20", "total") == 1);
  CHECK(count(s, "recipe", "gear20", "rejects_fired") == 0);
  CHECK(count(s, "lifetime", "", "rejects_fired") == 1);
  CHECK(count(s, "lifetime", "", "total") == 3);
}

TEST_CASE("a batch that cannot be written leaves nothing of itself, and the next one can") {
  const auto db = temp_db("full.db");
  EventStore s(db, EventStore::Access::cell);
  s.write(std::vector<StoreEntry>{part(1, true, Reason::none)});
  // The disk full: the file may not grow past what it has.
  sqlite3* raw = nullptr;
  REQUIRE(sqlite3_open(db.c_str(), &raw) == SQLITE_OK);
  sqlite3_int64 pages = 0;
  {
    sqlite3_stmt* st = nullptr;
    sqlite3_prepare_v2(raw, "PRAGMA page_count", -1, &st, nullptr);
    if (sqlite3_step(st) == SQLITE_ROW) pages = sqlite3_column_int64(st, 0);
    sqlite3_finalize(st);
  }
  sqlite3_close(raw);
  s.set_max_pages(static_cast<std::uint64_t>(pages));
  std::vector<StoreEntry> big;
  for (std::uint64_t i = 2; i < 2000; ++i) {
    PartRecord p = part(i, false, Reason::defect);
    p.picture = std::string(200, 'x');
    big.emplace_back(p);
  }
  CHECK_THROWS_AS(s.write(big), EventStoreError);
  CHECK(count(s, "lifetime", "", "total") == 1);
  CHECK_FALSE(s.part(2));
  s.set_max_pages(1u << 30);
  s.write(std::vector<StoreEntry>{part(2000, true, Reason::none)});
  CHECK(count(s, "lifetime", "", "total") == 2);
  CHECK(s.integrity_check() == "ok");
}

TEST_CASE("a second cell on the same database is refused, a reader is not") {
  const auto db = temp_db("lock.db");
  EventStore first(db, EventStore::Access::cell);
  CHECK_THROWS_WITH_AS(EventStore(db, EventStore::Access::cell), doctest::Contains("another cell"), EventStoreError);
  EventStore reader(db, EventStore::Access::read_only);
  CHECK(reader.counters("lifetime").size() == 1);
}

TEST_CASE("the store refuses a file it cannot open, naming it") {
  CHECK_THROWS_WITH_AS(EventStore("/nonexistent-dir/cell.db", EventStore::Access::cell),
                       doctest::Contains("/nonexistent-dir/cell.db"), EventStoreError);
  CHECK_THROWS_WITH_AS(EventStore("/nonexistent-dir/cell.db"), doctest::Contains("/nonexistent-dir/cell.db"),
                       EventStoreError);
}

TEST_CASE("queries return what a filter over every record returns, newest first, within the limit") {
  const auto db = temp_db("query.db");
  EventStore s(db, EventStore::Access::cell);
  std::mt19937 rng(16);
  const char* recipes[] = {"gear20", "can330", "washer"};
  std::vector<PartRecord> all;
  std::vector<StoreEntry> entries;
  std::int64_t t = 1'700'000'000'000'000'000;
  for (std::uint64_t seq = 1; seq <= 3000; ++seq) {
    t += 1'000'000 * static_cast<std::int64_t>(rng() % 5000);  // some share a millisecond
    const auto reason = static_cast<Reason>(rng() % cell::line::kReasonCount);
    PartRecord p = part(seq, reason == Reason::none, reason, recipes[rng() % 3], "s", t);
    all.push_back(p);
    entries.emplace_back(p);
  }
  s.write(entries);
  for (int trial = 0; trial < 200; ++trial) {
    PartQuery q;
    const std::int64_t a = all[rng() % all.size()].time_ns, b = all[rng() % all.size()].time_ns;
    if (rng() % 4) q.since_ns = std::min(a, b);
    if (rng() % 4) q.until_ns = std::max(a, b);
    if (rng() % 2) q.reason = cell::line::to_string(static_cast<Reason>(rng() % cell::line::kReasonCount));
    if (rng() % 3 == 0) q.recipe = recipes[rng() % 3];
    if (rng() % 3 == 0) q.accepted = rng() % 2 == 0;
    q.limit = 1 + rng() % 400;
    q.oldest_first = rng() % 5 == 0;
    std::vector<std::uint64_t> want;
    for (const PartRecord& p : all) {
      if (q.since_ns && p.time_ns < *q.since_ns) continue;
      if (q.until_ns && p.time_ns >= *q.until_ns) continue;
      if (q.reason && *q.reason != cell::line::to_string(p.event.verdict.reason)) continue;
      if (q.recipe && *q.recipe != p.recipe) continue;
      if (q.accepted && *q.accepted != p.event.verdict.accept) continue;
      want.push_back(p.seq);
    }
    if (!q.oldest_first) std::reverse(want.begin(), want.end());
    if (want.size() > q.limit) want.resize(q.limit);
    std::vector<std::uint64_t> got;
    for (const PartRecord& p : s.parts(q)) got.push_back(p.seq);
    INFO("trial " << trial);
    CHECK(got == want);
  }
}

TEST_CASE("a first-schema database is migrated: every row kept, the counters recounted from them") {
  const auto db = temp_db("v1.db");
  sqlite3* raw = nullptr;
  REQUIRE(sqlite3_open(db.c_str(), &raw) == SQLITE_OK);
  // The first cell's schema, as its files hold it.
  exec(raw, R"sql(
CREATE TABLE parts (seq INTEGER PRIMARY KEY, recipe TEXT NOT NULL, part_id INTEGER NOT NULL,
  capture_time_s REAL NOT NULL, belt_travel_mm REAL NOT NULL, belt_u_mm REAL NOT NULL, x_mm REAL NOT NULL,
  y_mm REAL NOT NULL, verdict TEXT NOT NULL, reason TEXT NOT NULL, score REAL NOT NULL, angle_deg REAL NOT NULL,
  size_along_mm REAL NOT NULL, size_across_mm REAL NOT NULL, defects INTEGER NOT NULL, defect_area_mm2 REAL NOT NULL,
  recorded_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ','now')));
CREATE INDEX parts_by_reason ON parts(reason);
CREATE TABLE counters (name TEXT PRIMARY KEY, value INTEGER NOT NULL);
INSERT INTO parts VALUES (1, 'gear20', 7, 1.5, 60, -40, 20, 1, 'accept', 'none', 0.97, 3, 20, 20, 0, 0, '2024-05-01T06:30:00.250Z');
INSERT INTO parts VALUES (2, 'gear20', 8, 2.5, 100, -60, 40, 2, 'reject', 'defect', 0.95, 4, 20, 20, 1, 6, '2024-05-01T06:30:01.000Z');
INSERT INTO parts VALUES (3, 'can330', 9, 3.5, 140, -80, 60, 3, 'reject', 'low_score', 0.4, 5, 33, 66, 0, 0, '2024-05-01T06:30:02.000Z');
INSERT INTO counters VALUES ('total', 1), ('rejected', 1), ('reject.low_score', 1);
)sql");
  sqlite3_close(raw);
  {
    EventStore s(db, EventStore::Access::cell);
    CHECK(s.next_seq() == 4);
    const auto p = s.part(2);
    REQUIRE(p);
    CHECK(p->recipe == "gear20");
    CHECK(p->event.part_id == 8);
    CHECK(p->event.verdict.reason == Reason::defect);
    CHECK(p->event.defect_area_mm2 == 6);
    CHECK(p->event.travel_at_capture_mm == 100);
    CHECK(p->time_ns == 1714545001'000'000'000);  // 2024-05-01T06:30:01Z
    CHECK(s.part(1)->time_ns == 1714545000'250'000'000);
    CHECK(count(s, "lifetime", "", "total") == 3);
    CHECK(count(s, "lifetime", "", "rejected") == 2);
    CHECK(count(s, "recipe", "gear20", "rejected.defect") == 1);
    CHECK(count(s, "recipe", "can330", "rejected.low_score") == 1);
    EventQuery q;
    q.kind = "schema_migrated";
    const auto events = s.events(q);
    REQUIRE(events.size() == 1);
    CHECK(events[0].detail.find("3 part records kept") != std::string::npos);
    CHECK(events[0].detail.find("reject.low_score=1") != std::string::npos);
    // Queried and written as any database of this schema.
    PartQuery pq;
    pq.reason = "defect";
    CHECK(s.parts(pq).size() == 1);
    s.write(std::vector<StoreEntry>{part(4, true, Reason::none)});
    CHECK(s.integrity_check() == "ok");
  }
  EventStore again(db, EventStore::Access::read_only);  // migrated once: readable as it is
  CHECK(count(again, "lifetime", "", "total") == 4);
}

TEST_CASE("a database written by a newer cell is refused, naming its schema") {
  const auto db = temp_db("newer.db");
  sqlite3* raw = nullptr;
  REQUIRE(sqlite3_open(db.c_str(), &raw) == SQLITE_OK);
  exec(raw, "CREATE TABLE parts (seq INTEGER PRIMARY KEY); PRAGMA user_version = 9;");
  sqlite3_close(raw);
  CHECK_THROWS_WITH_AS(EventStore(db, EventStore::Access::cell), doctest::Contains("schema 9"), EventStoreError);
}

TEST_CASE("recipe versions follow the recipe's files") {
  const auto dir = temp_db("recipe").parent_path() / "recipe-folder";
  std::filesystem::create_directories(dir);
  { std::ofstream(dir / "recipe.yaml") << "name: a\n"; }
  const std::string v1 = recipe_version_of(dir);
  CHECK(v1.size() == 12);
  CHECK(recipe_version_of(dir) == v1);
  { std::ofstream(dir / "recipe.yaml") << "name: b\n"; }
  CHECK(recipe_version_of(dir) != v1);
  { std::ofstream(dir / "README.md") << "notes\n"; }  // notes are not the recipe
  const std::string v2 = recipe_version_of(dir);
  { std::ofstream(dir / "README.md") << "other notes\n"; }
  CHECK(recipe_version_of(dir) == v2);
  CHECK(file_version_of(dir / "missing.yaml") == "missing");
}
