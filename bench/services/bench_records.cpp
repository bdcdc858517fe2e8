// Records benchmark (docs/records.md). Prints one JSON object with three sections:
//
//   frame_thread: what the frame thread spends on records per part (LineRecords' on_frame +
//     on_verdict + record, pictures and clips on, 5 % rejects), and how long a verdict waits for
//     its publication (submit to the writer's publish, after its batch committed), next to the
//     commit of one small batch alone (its fsync: the least a durable publication can wait).
//   throughput: part records written per second through EventStore::write, one part a
//     transaction and 1000 a transaction; baseline: raw sqlite3 inserts of a three-column row
//     with the same pragmas and transactions.
//   query: a database of --parts records (default 5 000 000, a month at ~2 parts/s) generated
//     here, then time range + reason queries as `cell events` asks them (newest first, limit
//     100); baseline: the same query forced to a full scan (NOT INDEXED).
//
// usage: bench_records [--parts N] [--dir DIR]   (DIR: where the databases go; default the temp
// directory; they are removed at the end)
#include <sqlite3.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "cell/services/event_store.hpp"
#include "cell/services/line_records.hpp"
#include "plc_io/clock.hpp"

using namespace cell::services;
using cell::line::Reason;
using Steady = std::chrono::steady_clock;

namespace {

double us_since(Steady::time_point t0) { return std::chrono::duration<double, std::micro>(Steady::now() - t0).count(); }

nlohmann::json spread(std::vector<double> v, const char* unit) {
  std::sort(v.begin(), v.end());
  auto at = [&v](double q) { return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))]; };
  const std::string u = unit;
  return {{"median_" + u, at(0.5)}, {"p99_" + u, at(0.99)}, {"max_" + u, v.back()}, {"n", v.size()}};
}

std::filesystem::path fresh(const std::filesystem::path& dir, const std::string& name) {
  const auto p = dir / name;
  for (const char* suffix : {"", "-wal", "-shm"}) std::filesystem::remove(p.string() + suffix);
  return p;
}

Reason reason_for(std::mt19937& rng) {
  // 95 % accepted; the rejects spread over the five reasons.
  if (rng() % 100 < 95) return Reason::none;
  return static_cast<Reason>(1 + rng() % (cell::line::kReasonCount - 1));
}

PartRecord part(std::uint64_t seq, Reason reason, std::int64_t time_ns, const char* recipe) {
  PartRecord p;
  p.seq = seq;
  p.run = 1;
  p.time_ns = time_ns;
  p.shift = "2026-01-01 06:00";
  p.recipe = recipe;
  p.recipe_version = "0123456789ab";
  p.method = "ncc";
  p.event.sequence = seq;
  p.event.part_id = seq;
  p.event.verdict = {reason == Reason::none, reason};
  p.event.score = reason == Reason::none ? 0.97 : 0.5;
  p.event.reject_scheduled = reason != Reason::none;
  if (reason == Reason::defect) p.defects = {{{100, 120, 8, 6}, 2.5}};
  p.outline = BoxPx{80, 60, 128, 128};
  return p;
}

nlohmann::json bench_frame_thread(const std::filesystem::path& dir) {
  RecordsConfig config;
  config.db = fresh(dir, "bench-frame.db");
  config.pictures_folder = dir / "bench-frame-pictures";
  std::filesystem::remove_all(config.pictures_folder);
  constexpr int kParts = 4000;
  std::vector<Steady::time_point> submitted(kParts + 2);
  std::vector<double> publish_us;
  publish_us.reserve(kParts);
  std::atomic<std::uint64_t> published{0};
  StartInfo start{"bench", {}, {}, "bench_records"};
  nlohmann::json out;
  {
    LineRecords records(config, start, [&](std::span<const PartRecord> batch) {
      for (const PartRecord& p : batch) publish_us.push_back(us_since(submitted[p.seq]));
      published += batch.size();
    });
    plc_io::VirtualClock clock;
    records.begin_batch(0, clock, {"gear20", 1, "0123456789ab", "ncc"});
    // Frames of a 640x480 camera at 100 frames/s on the line's clock, one part judged in each;
    // a few images in turn (a camera's buffers), drawn once.
    std::vector<cv::Mat> images;
    for (int i = 0; i < 8; ++i) {
      cv::Mat m(480, 640, CV_8UC1, cv::Scalar(40));
      cv::circle(m, {200 + 20 * i, 240}, 60, cv::Scalar(200), -1);
      images.push_back(m);
    }
    std::mt19937 rng(16);
    std::vector<double> cost_us;
    for (int i = 0; i < kParts; ++i) {
      clock.sleep_until(static_cast<plc_io::TimeNs>(i) * 10'000'000);
      cell::camera::Frame frame{images[static_cast<std::size_t>(i) % images.size()], clock.now(),
                                static_cast<std::uint64_t>(i)};
      cell::line::PartEvent e;
      e.sequence = static_cast<std::uint64_t>(i) + 1;
      e.part_id = e.sequence;
      e.capture_time = frame.exposure;
      const Reason reason = reason_for(rng);
      e.verdict = {reason == Reason::none, reason};
      e.reject_scheduled = reason != Reason::none;
      cell::line::Inspection in;
      in.located = true;
      in.outline_px = {140.0 + 20 * (i % 8), 180, 128, 128};
      if (reason == Reason::defect) in.defects.push_back({{200, 230, 10, 8}, 3.0});
      const auto t0 = Steady::now();
      submitted[records.records().next_seq()] = t0;
      records.on_frame(frame);
      records.on_verdict(e, &frame, &in);
      records.record(e);
      cost_us.push_back(us_since(t0));
      // The line's pace: a part every millisecond of wall time (the writer and the pictures
      // share the two cores with it, as on the cell).
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    records.end_batch();
    out["per_part"] = spread(cost_us, "us");
    out["publication_wait"] = spread(publish_us, "us");
    const RecordsHealth h = records.records().health();
    out["batches"] = h.batches;
    out["largest_batch"] = h.largest_batch;
    out["published"] = published.load();
    if (const Pictures* p = records.pictures()) {
      const PictureStats s = p->stats();
      out["pictures_written"] = s.pictures_written;
      out["clip_frames_written"] = s.clip_frames_written;
      out["dropped_queue"] = s.dropped_queue;
    }
  }
  // The least a durable publication waits: one small batch's commit alone (its fsync).
  {
    EventStore store(fresh(dir, "bench-commit.db"), EventStore::Access::cell);
    std::vector<double> commit_us;
    for (int i = 0; i < 200; ++i) {
      const std::vector<StoreEntry> batch{part(store.next_seq(), Reason::none, i, "gear20")};
      const auto t0 = Steady::now();
      store.write(batch);
      commit_us.push_back(us_since(t0));
    }
    out["one_part_commit"] = spread(commit_us, "us");
  }
  std::filesystem::remove_all(config.pictures_folder);
  return out;
}

void must(int rc, sqlite3* db, const char* what) {
  if (rc != SQLITE_OK && rc != SQLITE_DONE && rc != SQLITE_ROW) {
    std::cerr << what << ": " << sqlite3_errmsg(db) << "\n";
    std::exit(1);
  }
}

// Raw sqlite3: `n` rows of (seq, time_ns, reason), `per_tx` a transaction, WAL + FULL.
double raw_rows_per_s(const std::filesystem::path& file, int n, int per_tx) {
  sqlite3* db = nullptr;
  must(sqlite3_open(file.c_str(), &db), db, "open");
  must(sqlite3_exec(db, "PRAGMA journal_mode=WAL; PRAGMA synchronous=FULL; CREATE TABLE t(seq INTEGER PRIMARY KEY, "
                        "time_ns INTEGER, reason TEXT);",
                    nullptr, nullptr, nullptr),
       db, "schema");
  sqlite3_stmt* st = nullptr;
  must(sqlite3_prepare_v2(db, "INSERT INTO t VALUES (?, ?, 'none')", -1, &st, nullptr), db, "prepare");
  const auto t0 = Steady::now();
  for (int i = 0; i < n; i += per_tx) {
    must(sqlite3_exec(db, "BEGIN", nullptr, nullptr, nullptr), db, "begin");
    for (int j = i; j < std::min(n, i + per_tx); ++j) {
      sqlite3_bind_int64(st, 1, j + 1);
      sqlite3_bind_int64(st, 2, j);
      must(sqlite3_step(st), db, "insert");
      sqlite3_reset(st);
    }
    must(sqlite3_exec(db, "COMMIT", nullptr, nullptr, nullptr), db, "commit");
  }
  const double s = us_since(t0) / 1e6;
  sqlite3_finalize(st);
  sqlite3_close(db);
  return n / s;
}

double store_rows_per_s(const std::filesystem::path& file, int n, int per_tx) {
  EventStore store(file, EventStore::Access::cell);
  std::mt19937 rng(7);
  const auto t0 = Steady::now();
  for (int i = 0; i < n; i += per_tx) {
    std::vector<StoreEntry> batch;
    for (int j = i; j < std::min(n, i + per_tx); ++j) batch.emplace_back(part(store.next_seq() + static_cast<std::uint64_t>(j - i), reason_for(rng), j, "gear20"));
    store.write(batch);
  }
  return n / (us_since(t0) / 1e6);
}

nlohmann::json bench_throughput(const std::filesystem::path& dir) {
  nlohmann::json out;
  for (const auto& [n, per_tx] : {std::pair{300, 1}, std::pair{100000, 1000}}) {
    const std::string key = "parts_per_s_" + std::to_string(per_tx) + "_per_transaction";
    out[key] = store_rows_per_s(fresh(dir, "bench-tp.db"), n, per_tx);
    out["baseline_raw_" + key] = raw_rows_per_s(fresh(dir, "bench-raw.db"), n, per_tx);
  }
  return out;
}

nlohmann::json bench_query(const std::filesystem::path& dir, std::uint64_t parts) {
  const auto file = fresh(dir, "bench-query.db");
  nlohmann::json out;
  const std::int64_t t_start = 1'767'225'600'000'000'000;  // 2026-01-01T00:00Z
  const std::int64_t span_ns = 30LL * 86400 * 1'000'000'000;  // a month
  const std::int64_t step_ns = span_ns / static_cast<std::int64_t>(parts);
  const char* recipes[] = {"gear20", "can330", "washer"};
  {
    EventStore store(file, EventStore::Access::cell);
    std::mt19937 rng(5);
    const auto t0 = Steady::now();
    constexpr std::uint64_t kBatch = 50000;
    for (std::uint64_t i = 0; i < parts; i += kBatch) {
      std::vector<StoreEntry> batch;
      for (std::uint64_t j = i; j < std::min(parts, i + kBatch); ++j)
        batch.emplace_back(part(j + 1, reason_for(rng), t_start + static_cast<std::int64_t>(j) * step_ns, recipes[j % 3]));
      store.write(batch);
    }
    out["parts"] = parts;
    out["generate_s"] = us_since(t0) / 1e6;
    out["db_mb"] = static_cast<double>(std::filesystem::file_size(file)) / (1 << 20);
  }
  EventStore store(file, EventStore::Access::read_only);
  std::mt19937 rng(9);
  const char* reasons[] = {"defect", "size", "low_score", "no_match", "not_inspected", "none"};
  std::vector<double> hour_ms, day_ms, week_ms;
  std::uint64_t rows = 0;
  for (int i = 0; i < 60; ++i) {
    for (auto [len_ns, into] : {std::pair{3600LL * 1'000'000'000, &hour_ms}, std::pair{86400LL * 1'000'000'000, &day_ms},
                                std::pair{7 * 86400LL * 1'000'000'000, &week_ms}}) {
      PartQuery q;
      q.since_ns = t_start + static_cast<std::int64_t>(rng() % static_cast<std::uint64_t>(span_ns - len_ns));
      q.until_ns = *q.since_ns + len_ns;
      q.reason = reasons[rng() % 6];
      const auto t0 = Steady::now();
      rows += store.parts(q).size();
      into->push_back(us_since(t0) / 1000);
    }
  }
  out["hour_and_reason_limit_100"] = spread(hour_ms, "ms");
  out["day_and_reason_limit_100"] = spread(day_ms, "ms");
  out["week_and_reason_limit_100"] = spread(week_ms, "ms");
  out["rows_returned"] = rows;
  // Baseline: the day + reason query as a full scan, three times.
  sqlite3* db = nullptr;
  must(sqlite3_open_v2(file.c_str(), &db, SQLITE_OPEN_READONLY, nullptr), db, "open");
  std::vector<double> scan_ms;
  for (int i = 0; i < 3; ++i) {
    sqlite3_stmt* st = nullptr;
    must(sqlite3_prepare_v2(db, "SELECT * FROM parts NOT INDEXED WHERE time_ns >= ? AND time_ns < ? AND reason = 'defect' "
                                "ORDER BY time_ns DESC, seq DESC LIMIT 100",
                            -1, &st, nullptr),
         db, "prepare scan");
    const std::int64_t since = t_start + static_cast<std::int64_t>(i + 3) * 86400LL * 1'000'000'000;
    sqlite3_bind_int64(st, 1, since);
    sqlite3_bind_int64(st, 2, since + 86400LL * 1'000'000'000);
    const auto t0 = Steady::now();
    while (sqlite3_step(st) == SQLITE_ROW) {
    }
    scan_ms.push_back(us_since(t0) / 1000);
    sqlite3_finalize(st);
  }
  sqlite3_close(db);
  out["baseline_full_scan_day_and_reason"] = spread(scan_ms, "ms");
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  std::uint64_t parts = 5'000'000;
  std::filesystem::path dir = std::filesystem::temp_directory_path() / ("cell-bench-records-" + std::to_string(getpid()));
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--parts") parts = std::stoull(argv[i + 1]);
    else if (a == "--dir") dir = argv[i + 1];
    else {
      std::cerr << "usage: bench_records [--parts N] [--dir DIR]\n";
      return 2;
    }
  }
  std::filesystem::create_directories(dir);
  nlohmann::json out;
  out["frame_thread"] = bench_frame_thread(dir);
  out["throughput"] = bench_throughput(dir);
  out["query"] = bench_query(dir, parts);
  for (const char* name : {"bench-frame.db", "bench-commit.db", "bench-tp.db", "bench-raw.db", "bench-query.db"})
    fresh(dir, name);
  std::cout << out.dump(2) << std::endl;
}
