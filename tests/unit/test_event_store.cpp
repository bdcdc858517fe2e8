#include <doctest/doctest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <random>
#include <set>

#include "cell/services/event_store.hpp"

using cell::services::EventStore;
using cell::line::PartEvent;
using cell::line::Reason;

namespace {

std::filesystem::path temp_db(const char* name) {
  auto dir = std::filesystem::temp_directory_path() / ("cell-test-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  auto p = dir / name;
  for (const char* suffix : {"", "-wal", "-shm"}) std::filesystem::remove(p.string() + suffix);
  return p;
}

PartEvent event(bool accept, Reason reason, double u) {
  PartEvent e;
  e.verdict = {accept, reason};
  e.belt_u_mm = u;
  e.score = accept ? 0.97 : 0.41;
  return e;
}

}  // namespace

TEST_CASE("event store keeps verdicts and counters across reopening") {
  const auto db = temp_db("reopen.db");
  {
    EventStore s(db);
    CHECK(s.record(event(true, Reason::none, -10), "gear20") == 1);
    CHECK(s.record(event(false, Reason::defect, -50), "gear20") == 2);
    CHECK(s.record(event(false, Reason::not_inspected, -90), "gear20") == 3);
  }
  EventStore s(db);
  auto c = s.counters();
  CHECK(c["total"] == 3);
  CHECK(c["accepted"] == 1);
  CHECK(c["rejected"] == 2);
  CHECK(c["reject.defect"] == 1);
  CHECK(c["reject.not_inspected"] == 1);
  CHECK(s.record(event(true, Reason::none, -130), "gear20") == 4);  // sequence continues
  const auto rejects = s.history(10, true);
  REQUIRE(rejects.size() == 2);
  CHECK(rejects[0].seq == 3);  // newest first
  CHECK(rejects[0].reason == "not_inspected");
  CHECK(s.history(10, true, std::string("defect")).size() == 1);
  s.reset_counters();
  CHECK(s.counters().empty());
  CHECK(s.history(100, false).size() == 4);  // the history is kept
}

TEST_CASE("event store refuses a file it cannot open, naming it") {
  try {
    EventStore s("/nonexistent-dir/cell.db");
    FAIL("opened a file in a missing directory");
  } catch (const cell::services::EventStoreError& e) {
    CHECK(std::string(e.what()).find("/nonexistent-dir/cell.db") != std::string::npos);
  }
}

TEST_CASE("no acknowledged verdict is lost when the writer is killed") {
  const auto db = temp_db("kill.db");
  std::mt19937 rng(7);
  std::set<std::uint64_t> acknowledged;
  for (int round = 0; round < 5; ++round) {
    int fds[2];
    REQUIRE(pipe(fds) == 0);
    const pid_t child = fork();
    REQUIRE(child >= 0);
    if (child == 0) {
      close(fds[0]);
      EventStore s(db);
      for (int i = 0; i < 100000; ++i) {
        const std::uint64_t seq = s.record(event(i % 3 != 0, i % 3 ? Reason::none : Reason::defect, i), "can330");
        if (write(fds[1], &seq, sizeof seq) != sizeof seq) _exit(1);
      }
      _exit(0);
    }
    close(fds[1]);
    // Let it write a random number of rows, then kill it mid-stream.
    const int wanted = 5 + static_cast<int>(rng() % 40);
    std::uint64_t seq = 0;
    for (int i = 0; i < wanted && read(fds[0], &seq, sizeof seq) == sizeof seq; ++i) acknowledged.insert(seq);
    kill(child, SIGKILL);
    while (read(fds[0], &seq, sizeof seq) == sizeof seq) acknowledged.insert(seq);
    close(fds[0]);
    waitpid(child, nullptr, 0);
  }
  EventStore s(db);
  std::set<std::uint64_t> stored;
  for (const auto& p : s.history(1000000, false)) stored.insert(p.seq);
  for (auto seq : acknowledged) CHECK(stored.contains(seq));
  CHECK(s.counters()["total"] == stored.size());  // counters and rows committed together
  CHECK(acknowledged.size() >= 25);
}
