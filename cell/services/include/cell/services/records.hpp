#pragma once
// The running cell's records (docs/records.md): the frame thread hands each verdict over and goes
// on at once (its reject is already scheduled); a writer thread writes what has been handed over
// in one transaction (a batch: everything that arrived while the previous one committed) and,
// once it has committed, publishes the batch's verdicts (to the PLC map, the event stream). So a
// verdict is durable before anyone hears of it, and its publication waits for its own batch
// only. A batch that cannot be written is the record fault: latched, logged, its verdicts never
// published, and the cell keeps running; the writer never throws.
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "cell/services/event_store.hpp"
#include "cell/services/records_config.hpp"

namespace cell::services {

struct RecordsHealth {
  bool fault = false;                  // latched until clear_fault(): a batch failed, or the writer fell behind
  std::uint64_t failed_batches = 0;    // batches that could not be committed
  std::uint64_t unrecorded_parts = 0;  // their verdicts: not in the database, never published
  std::uint64_t batches = 0;           // committed
  std::uint64_t parts = 0;             // part records committed
  std::size_t queued = 0;              // entries handed over, not yet written
  std::size_t largest_batch = 0;
  std::string last_error;
};

// What a start records beside itself: the files it runs from (a change since the last start is a
// cell event of its own).
struct StartInfo {
  std::string cell;
  std::filesystem::path line_file, calibration_file;
  std::string detail;
};

class Records {
 public:
  // Called on the writer thread with the part records of each committed batch, in order.
  using Publish = std::function<void(std::span<const PartRecord>)>;
  using WallClock = std::function<std::int64_t()>;  // ns since 1970 (UTC)

  // `store` opened for the cell. Throws std::invalid_argument for a bad configuration.
  Records(std::unique_ptr<EventStore> store, RecordsConfig config, Publish publish, WallClock clock = {});
  ~Records();  // stop("the cell stopped")
  Records(const Records&) = delete;
  Records& operator=(const Records&) = delete;

  // Writes the run's start (and a change of the line file or calibration since the last start),
  // then starts the writer. Throws EventStoreError when the database cannot take it: the cell does
  // not start without its records.
  void start(const StartInfo& info);
  // Writes everything handed over, then the stop event, and ends the writer. Idempotent.
  void stop(const std::string& why);

  // The frame thread's hand-off: numbers the record (returned), stamps its time, queues it. Never
  // waits for the disk.
  std::uint64_t submit(PartRecord record);
  // The record number the next submit() gives (the frame thread names a part's picture by it).
  std::uint64_t next_seq() const;
  // The reject of part `part_id` of loop `batch` was fired (ok: the output took it), or its
  // confirmation window closed. From any thread; matched to the part's record.
  void fired(std::uint32_t batch, std::uint64_t part_id, double at_s, bool ok);
  void confirmation(std::uint32_t batch, std::uint64_t part_id, bool confirmed, double at_s);
  // A cell event (recipe change, fault, recovery, ...), with who asked and the active recipe.
  void event(std::string kind, std::string who, std::string detail, std::string recipe = {});
  // Zeroes the shift and recipe counters (never the lifetime ones), recorded with who and why, in
  // order with the verdicts around it.
  void reset_counters(std::string who, std::string why);
  // Waits until everything handed over so far is written (or has failed).
  void flush();

  RecordsHealth health() const;
  void clear_fault();
  std::uint64_t run() const { return run_; }
  const std::filesystem::path& db() const { return db_; }

 private:
  struct Update {
    std::uint32_t batch;
    std::uint64_t part_id;
    PartUpdate update;
  };
  void enqueue(StoreEntry entry);  // caller holds mutex_
  void update(Update u);
  void write_loop();
  void write_batch(std::vector<StoreEntry>& batch);
  void fail_batch(const std::vector<StoreEntry>& batch, const std::string& why);
  std::int64_t now_ns() const;

  std::unique_ptr<EventStore> store_;
  RecordsConfig config_;
  std::vector<int> shift_starts_;
  Publish publish_;
  WallClock clock_;
  std::filesystem::path db_;
  std::uint64_t run_ = 0;

  mutable std::mutex mutex_;
  std::condition_variable wake_, written_;
  std::vector<StoreEntry> pending_;
  std::uint64_t handed_ = 0, written_upto_ = 0;  // entries handed over; entries written or failed
  std::uint64_t next_seq_ = 1;
  // Rejects waiting for their pulse or confirmation, by (batch, part id); updates that came first.
  std::map<std::pair<std::uint32_t, std::uint64_t>, std::uint64_t> open_rejects_;
  std::map<std::pair<std::uint32_t, std::uint64_t>, std::vector<PartUpdate>> early_;
  RecordsHealth health_;
  std::string fault_note_;  // a failure to tell in the next batch that commits
  bool stopping_ = false, started_ = false, stopped_ = false;
  std::thread writer_;
};

}  // namespace cell::services
