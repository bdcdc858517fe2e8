// The records' writer: a verdict is published only once its record has committed (another
// connection sees it when the publisher is called), each exactly once and in order; a batch that
// cannot be written is the record fault, its verdicts never published, and the cell's next batch
// that commits tells of it.
#include <doctest/doctest.h>

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <mutex>
#include <vector>

#include "cell/services/cell_faults.hpp"
#include "cell/services/line_records.hpp"
#include "cell/services/records.hpp"

using namespace cell::services;
using cell::line::Reason;

namespace {

std::filesystem::path temp_db(const std::string& name) {
  auto dir = std::filesystem::temp_directory_path() / ("cell-test-records-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  auto p = dir / name;
  for (const char* suffix : {"", "-wal", "-shm"}) std::filesystem::remove(p.string() + suffix);
  return p;
}

PartRecord verdict(std::uint64_t part_id, bool accept, std::string filler = {}) {
  PartRecord r;
  r.recipe = "gear20";
  r.event.sequence = part_id;
  r.event.part_id = part_id;
  r.event.verdict = {accept, accept ? Reason::none : Reason::defect};
  r.picture = std::move(filler);  // room taken on disk, for the full-disk case
  return r;
}

RecordsConfig config_for(const std::filesystem::path& db) {
  RecordsConfig c;
  c.db = db;
  c.pictures = false;
  return c;
}

std::uint64_t lifetime(const EventStore& s, const char* name) { return s.counters("lifetime").at(0).values.at(name); }

}  // namespace

TEST_CASE("each verdict is published once, in order, and only after its record has committed") {
  const auto db = temp_db("publish.db");
  std::mutex m;
  std::vector<std::uint64_t> published;
  std::atomic<int> not_yet_durable{0};
  std::unique_ptr<EventStore> reader;
  {
    Records records(std::make_unique<EventStore>(db, EventStore::Access::cell), config_for(db),
                    [&](std::span<const PartRecord> batch) {
                      std::lock_guard lock(m);
                      for (const PartRecord& p : batch) {
                        // Another connection: only what has committed is there.
                        if (!reader->part(p.seq)) ++not_yet_durable;
                        published.push_back(p.seq);
                      }
                    });
    records.start({"test", {}, {}, ""});
    reader = std::make_unique<EventStore>(db, EventStore::Access::read_only);
    std::vector<std::uint64_t> given;
    for (std::uint64_t i = 1; i <= 500; ++i) given.push_back(records.submit(verdict(i, i % 7 != 0)));
    records.flush();
    CHECK(given.front() == 1);
    CHECK(given.back() == 500);
    const RecordsHealth h = records.health();
    CHECK_FALSE(h.fault);
    CHECK(h.parts == 500);
    CHECK(h.batches >= 1);
    std::lock_guard lock(m);
    CHECK(published == given);
  }
  CHECK(not_yet_durable == 0);
  CHECK(lifetime(*reader, "total") == 500);
  CHECK(lifetime(*reader, "rejected.defect") == 71);  // 7, 14, ..., 497
  EventQuery q;
  q.kind = "stop";
  CHECK(reader->events(q).size() == 1);
}

TEST_CASE("a batch that cannot be written is the record fault: never published, told by the next batch") {
  const auto db = temp_db("fault.db");
  std::mutex m;
  std::vector<std::uint64_t> published;
  auto store = std::make_unique<EventStore>(db, EventStore::Access::cell);
  EventStore* raw = store.get();
  Records records(std::move(store), config_for(db), [&](std::span<const PartRecord> batch) {
    std::lock_guard lock(m);
    for (const PartRecord& p : batch) published.push_back(p.seq);
  });
  records.start({"test", {}, {}, ""});
  records.submit(verdict(1, true));
  records.flush();
  // The disk full: the file may not grow; a batch of large records cannot commit.
  raw->set_max_pages(std::filesystem::file_size(db) / 4096 + 1);
  std::vector<std::uint64_t> lost;
  for (std::uint64_t i = 2; i <= 400; ++i) lost.push_back(records.submit(verdict(i, false, std::string(2000, 'x'))));
  records.flush();
  RecordsHealth h = records.health();
  CHECK(h.fault);
  CHECK(h.failed_batches >= 1);
  CHECK(h.unrecorded_parts >= 1);
  CHECK_FALSE(h.last_error.empty());
  {
    std::lock_guard lock(m);
    // Every published verdict has its record.
    for (const std::uint64_t seq : published) CHECK(raw->part(seq));
    CHECK(published.size() + h.unrecorded_parts == 400);
  }
  // Room again: the cell goes on; the fault stays latched until cleared, and is a cell event.
  raw->set_max_pages(1u << 30);
  const std::uint64_t after = records.submit(verdict(401, true));
  records.flush();
  INFO("after the disk has room: " << records.health().last_error << ", failed batches " << records.health().failed_batches);
  CHECK(records.health().fault);
  records.clear_fault();
  CHECK_FALSE(records.health().fault);
  {
    std::lock_guard lock(m);
    CHECK(published.back() == after);
  }
  CHECK(after == 401);  // numbers handed out are never reused
  EventQuery q;
  q.kind = "fault";
  const auto faults = raw->events(q);
  REQUIRE(faults.size() >= 1);
  CHECK(faults[0].detail.find("could not be written") != std::string::npos);
  CHECK(lifetime(*raw, "total") == 401 - h.unrecorded_parts);
  CHECK(raw->integrity_check() == "ok");
}

TEST_CASE("a counter reset is written in order with the verdicts around it") {
  const auto db = temp_db("reset.db");
  Records records(std::make_unique<EventStore>(db, EventStore::Access::cell), config_for(db),
                  [](std::span<const PartRecord>) {});
  records.start({"test", {}, {}, ""});
  for (std::uint64_t i = 1; i <= 30; ++i) records.submit(verdict(i, true));
  records.reset_counters("plc", "reset bit");
  for (std::uint64_t i = 31; i <= 40; ++i) records.submit(verdict(i, false));
  records.flush();
  EventStore reader(db, EventStore::Access::read_only);
  CHECK(lifetime(reader, "total") == 40);
  const auto recipe = reader.counters("recipe");
  REQUIRE(recipe.size() == 1);
  CHECK(recipe[0].values.at("total") == 10);
  CHECK(recipe[0].values.at("rejected") == 10);
  const auto resets = reader.resets();
  REQUIRE(resets.size() == 1);
  CHECK(resets[0].after_seq == 30);
  CHECK(resets[0].who == "plc");
}

TEST_CASE("a start tells of the last run that ended without a stop, not of maintenance's reset after it") {
  const auto db = temp_db("start.db");
  auto start_detail = [&db] {
    Records r(std::make_unique<EventStore>(db, EventStore::Access::cell), config_for(db), [](std::span<const PartRecord>) {});
    r.start({"test", {}, {}, ""});
    r.stop("done");
    EventQuery q;
    q.kind = "start";
    q.limit = 1;
    return EventStore(db, EventStore::Access::read_only).events(q).at(0).detail;
  };
  CHECK(start_detail().find("without a stop") == std::string::npos);
  {
    EventStore m(db, EventStore::Access::maintenance);
    m.write(std::vector<StoreEntry>{CounterReset{5, 0, "alice", "new shift"}});
  }
  CHECK(start_detail().find("without a stop") == std::string::npos);  // run 1 stopped; the reset is no run
  {
    // A run killed after its start: its start is the last run event.
    const std::int64_t now = std::chrono::duration_cast<std::chrono::nanoseconds>(
                                 std::chrono::system_clock::now().time_since_epoch()).count();
    EventStore m(db, EventStore::Access::maintenance);
    m.write(std::vector<StoreEntry>{CellEvent{0, now, 7, "start", "", "run 7", "", ""},
                                    CounterReset{now + 1, 0, "alice", "after the kill"}});
  }
  CHECK(start_detail().find("run 7 ended without a stop") != std::string::npos);
}

TEST_CASE("the line's fault events are named as the PLC's fault table numbers them, each start and recovery once") {
  const auto db = temp_db("line-faults.db");
  {
    LineRecords line(config_for(db), {"test", {}, {}, ""}, [](std::span<const PartRecord>) {});
    ::plc_io::FaultTable t;
    line.watch(t, false);  // nothing active: no event
    t.set_active(::plc_io::FaultCode::belt, true);
    line.watch(t, true);
    line.watch(t, true);  // still on: told once
    t.set_active(::plc_io::FaultCode::head, true);
    t.set_active(::plc_io::FaultCode::record, true);  // the records tell of their own
    line.watch(t, true);
    t.set_active(::plc_io::FaultCode::belt, false);
    line.watch(t, false);
    line.records().flush();
  }
  EventStore reader(db, EventStore::Access::read_only);
  std::vector<std::string> told;
  for (const char* kind : {"fault", "recovery"}) {
    EventQuery q;
    q.kind = kind;
    for (const auto& e : reader.events(q)) told.push_back(std::string(kind) + ": " + e.detail);
  }
  std::sort(told.begin(), told.end());
  const std::vector<std::string> want = {
      "fault: belt (fault code 6): " + std::string(fault_text(::plc_io::FaultCode::belt).title),
      "fault: head (fault code 9): " + std::string(fault_text(::plc_io::FaultCode::head).title),
      "fault: safe_state: every part is rejected as not inspected",
      "recovery: belt (fault code 6): " + std::string(fault_text(::plc_io::FaultCode::belt).title),
      "recovery: safe_state: every part is rejected as not inspected",
  };
  CHECK(told == want);
}
