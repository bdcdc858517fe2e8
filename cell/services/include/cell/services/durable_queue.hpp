#pragma once
// A queue of messages on disk that survives a broker outage and a restart of the cell, drained in
// order: an append-only log (`queue.log`: each record its length, sequence, flags, topic, payload
// and a checksum) and an acknowledgement mark (`queue.ack`: the log offset and sequence up to which
// the broker has acknowledged). A record cut short by a crash fails its checksum and is dropped
// with what follows it; a mark past the log's end (a crash while the log was being emptied) is
// taken as everything acknowledged. Not thread-safe: one owner (the MQTT publisher's thread).
#include <cstdint>
#include <deque>
#include <filesystem>
#include <string>
#include <vector>

namespace cell::services {

struct QueuedMessage {
  std::uint64_t seq = 0;  // 1, 2, ... for the queue's life, across restarts
  std::string topic;
  std::string payload;
  bool retain = false;
};

class DurableQueue {
 public:
  // Opens (creating) `folder`/queue.log and queue.ack. Throws std::runtime_error naming the file.
  // `max_bytes`: past it, the oldest messages are dropped (and counted) to make room.
  DurableQueue(std::filesystem::path folder, std::uint64_t max_bytes);
  ~DurableQueue();
  DurableQueue(const DurableQueue&) = delete;
  DurableQueue& operator=(const DurableQueue&) = delete;

  // Appends the messages (their seq assigned here) and syncs the log once. Throws on a write or
  // sync failure.
  void append(std::vector<QueuedMessage>& messages);
  bool empty() const { return pending_.empty(); }
  std::size_t size() const { return pending_.size(); }
  const QueuedMessage& front() const { return pending_.front().message; }
  // The front message is acknowledged: the mark moves past it (synced by sync_ack()).
  void pop_front();
  // Writes and syncs the mark, when it moved; empties the log when all is acknowledged and it grew.
  void sync_ack();
  std::uint64_t dropped() const { return dropped_; }
  std::uint64_t next_seq() const { return next_seq_; }

 private:
  struct Entry {
    QueuedMessage message;
    std::uint64_t end_offset = 0;  // where the record after it starts
  };
  void load();
  void write_mark();

  std::filesystem::path log_path_, ack_path_;
  int log_fd_ = -1, ack_fd_ = -1;
  std::uint64_t max_bytes_;
  std::deque<Entry> pending_;
  std::uint64_t log_size_ = 0, acked_offset_ = 0, acked_seq_ = 0, next_seq_ = 1, dropped_ = 0;
  std::uint64_t pending_bytes_ = 0;
  bool mark_dirty_ = false;
};

}  // namespace cell::services
