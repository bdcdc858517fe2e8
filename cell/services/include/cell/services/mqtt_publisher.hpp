#pragma once
// The plant's view: each verdict and, now and then, the counters, published to an MQTT broker
// (libmosquitto) at QoS 1, on topics per line and cell (docs/mqtt.md):
//   PREFIX/LINE/CELL/verdict    one message per verdict, in order
//   PREFIX/LINE/CELL/counters   the counters (retained: a newcomer sees the latest)
//   PREFIX/LINE/CELL/status     "online" / "offline" (retained; offline is the broker's will)
// Verdicts and counters go through a file-backed queue first, on the publisher's own thread, so a
// broker outage or a restart of the cell loses nothing: the queue drains in order, one message in
// flight at a time, each removed only when the broker acknowledged it. Whoever publishes (the
// records' writer once a verdict is durable, or the processing thread) only hands a message over
// (a mutex and a vector); it never waits for the broker or the disk.
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "cell/line/cell_loop.hpp"
#include "cell/services/durable_queue.hpp"
#include "cell/services/metrics.hpp"

namespace cell::services {

struct MqttConfig {
  std::string host = "127.0.0.1";
  int port = 1883;
  std::string client_id;             // empty: cell-LINE-CELL
  std::string topic_prefix = "cell";
  std::string line = "line1";        // the plant's name of the line
  std::string cell = "cell";         // the cell's name (line.name)
  int keepalive_s = 30;
  std::filesystem::path queue_dir = "mqtt-queue";
  std::uint64_t queue_max_bytes = 256ull << 20;
  double counters_interval_s = 5.0;  // the counters are published at most this often
  int reconnect_max_ms = 5000;       // the wait between attempts doubles from 100 ms up to this
};

// The topics of a cell.
std::string mqtt_topic(const MqttConfig& c, const std::string& leaf);

// The payloads (JSON), for the publisher and its tests.
std::string verdict_payload(const MqttConfig& c, const line::PartEvent& e, std::uint64_t number, const std::string& recipe,
                            std::int64_t unix_ms);
std::string counters_payload(const MqttConfig& c, const line::Counters& counters, const std::string& recipe,
                             std::int64_t unix_ms);

class MqttPublisher {
 public:
  explicit MqttPublisher(MqttConfig config);  // opens the queue (throws naming its file)
  ~MqttPublisher();
  MqttPublisher(const MqttPublisher&) = delete;
  MqttPublisher& operator=(const MqttPublisher&) = delete;

  void start();
  // Drains what was handed over into the queue, tries for a while to deliver it, and stops.
  void stop(std::chrono::milliseconds drain_for = std::chrono::milliseconds(2000));

  // Any thread, in order: verdict `number` (cell-wide: the record's number, or 1, 2, ... unrecorded).
  void verdict(const line::PartEvent& e, std::uint64_t number, const std::string& recipe);
  // The processing thread, every cycle: the counters go out when the interval has passed (or `now`).
  void counters(const line::Counters& c, const std::string& recipe, bool now = false);

  PublisherState state() const;

 private:
  struct Connection;
  void run();
  void hand_over(QueuedMessage m);
  void take_inbox();
  bool deliver(Connection& conn);

  MqttConfig config_;
  DurableQueue queue_;  // the publisher's thread only (once started)
  std::thread thread_;
  std::atomic<bool> stopping_{false};
  std::chrono::steady_clock::time_point drain_until_{};
  std::mutex mutex_;
  std::condition_variable wake_;
  std::vector<QueuedMessage> inbox_;  // guarded by mutex_
  std::chrono::steady_clock::time_point next_counters_{};  // processing thread only
  std::atomic<bool> connected_{false};
  std::atomic<std::uint64_t> queued_{0}, published_{0};
};

}  // namespace cell::services
