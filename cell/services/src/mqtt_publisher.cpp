#include "cell/services/mqtt_publisher.hpp"

#include <mosquitto.h>

#include <mutex>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cell/services/live_feed.hpp"
#include "plc_io/log.hpp"

namespace cell::services {
namespace {

using Clock = std::chrono::steady_clock;
constexpr int kQos = 1;                          // at least once; the payload's numbers tell repeats apart
constexpr std::chrono::milliseconds kLoopWait{10};  // mosquitto_loop's wait: the latency of an idle queue

void init_library() {
  static std::once_flag once;
  std::call_once(once, [] { mosquitto_lib_init(); });
}

}  // namespace

std::string mqtt_topic(const MqttConfig& c, const std::string& leaf) {
  return c.topic_prefix + "/" + c.line + "/" + c.cell + "/" + leaf;
}

std::string verdict_payload(const MqttConfig& c, const line::PartEvent& e, std::uint64_t number, const std::string& recipe,
                            std::int64_t unix_ms) {
  return nlohmann::json{{"line", c.line}, {"cell", c.cell}, {"n", number}, {"time_unix_ms", unix_ms}, {"recipe", recipe},
                        {"verdict", e.verdict.accept ? "accept" : "reject"}, {"reason", line::to_string(e.verdict.reason)},
                        {"score", e.score}, {"part_id", e.part_id}, {"x_mm", e.x_mm}, {"y_mm", e.y_mm},
                        {"angle_deg", e.angle_deg}, {"size_along_mm", e.size_along_mm}, {"size_across_mm", e.size_across_mm},
                        {"defects", e.defect_count}, {"defect_area_mm2", e.defect_area_mm2},
                        {"processing_ms", e.processing_ms}, {"reject_scheduled", e.reject_scheduled}}
      .dump();
}

std::string counters_payload(const MqttConfig& c, const line::Counters& k, const std::string& recipe, std::int64_t unix_ms) {
  nlohmann::json by = nlohmann::json::object();
  for (std::size_t i = 1; i < line::kReasonCount; ++i) by[line::to_string(static_cast<line::Reason>(i))] = k.rejected_by_reason[i];
  return nlohmann::json{{"line", c.line}, {"cell", c.cell}, {"time_unix_ms", unix_ms}, {"recipe", recipe},
                        {"parts", k.parts}, {"accepted", k.accepted}, {"rejected", k.rejected}, {"rejected_by_reason", by},
                        {"rejects_fired", k.rejects_fired}, {"frames", k.frames}, {"camera_faults", k.camera_faults}}
      .dump();
}

// One connection to the broker: a new libmosquitto client each time, so a message in flight when
// the link dropped is sent again by us alone, once, on the next connection.
struct MqttPublisher::Connection {
  mosquitto* mosq = nullptr;
  bool connected = false, lost = false, acked = false;
  int inflight_mid = -1;

  explicit Connection(const MqttConfig& c) {
    const std::string id = c.client_id.empty() ? "cell-" + c.line + "-" + c.cell : c.client_id;
    mosq = mosquitto_new(id.c_str(), true, this);
    if (mosq == nullptr) throw std::runtime_error("mqtt: cannot create a client");
    mosquitto_connect_callback_set(mosq, [](mosquitto*, void* self, int rc) {
      auto* conn = static_cast<Connection*>(self);
      conn->connected = rc == 0;
      conn->lost = rc != 0;
    });
    mosquitto_disconnect_callback_set(mosq, [](mosquitto*, void* self, int) { static_cast<Connection*>(self)->lost = true; });
    mosquitto_publish_callback_set(mosq, [](mosquitto*, void* self, int mid) {
      auto* conn = static_cast<Connection*>(self);
      if (mid == conn->inflight_mid) conn->acked = true;
    });
    const std::string offline = "offline";
    mosquitto_will_set(mosq, mqtt_topic(c, "status").c_str(), static_cast<int>(offline.size()), offline.data(), kQos, true);
  }
  ~Connection() { mosquitto_destroy(mosq); }
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;
};

MqttPublisher::MqttPublisher(MqttConfig config) : config_(std::move(config)), queue_(config_.queue_dir, config_.queue_max_bytes) {
  init_library();
  queued_ = queue_.size();
}

MqttPublisher::~MqttPublisher() { stop(std::chrono::milliseconds(0)); }

void MqttPublisher::start() {
  if (thread_.joinable()) return;
  stopping_ = false;
  thread_ = std::thread([this] { run(); });
}

void MqttPublisher::stop(std::chrono::milliseconds drain_for) {
  if (!thread_.joinable()) return;
  {
    std::lock_guard lock(mutex_);
    drain_until_ = Clock::now() + drain_for;
    stopping_ = true;
  }
  wake_.notify_all();
  thread_.join();
}

void MqttPublisher::hand_over(QueuedMessage m) {
  {
    std::lock_guard lock(mutex_);
    inbox_.push_back(std::move(m));
  }
  ++queued_;
  wake_.notify_all();
}

void MqttPublisher::verdict(const line::PartEvent& e, std::uint64_t number, const std::string& recipe) {
  hand_over({0, mqtt_topic(config_, "verdict"), verdict_payload(config_, e, number, recipe, unix_ms_now()), false});
}

void MqttPublisher::counters(const line::Counters& c, const std::string& recipe, bool now) {
  const auto t = Clock::now();
  if (!now && t < next_counters_) return;
  next_counters_ = t + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(config_.counters_interval_s));
  hand_over({0, mqtt_topic(config_, "counters"), counters_payload(config_, c, recipe, unix_ms_now()), true});
}

PublisherState MqttPublisher::state() const { return {connected_.load(), queued_.load(), published_.load()}; }

void MqttPublisher::take_inbox() {
  std::vector<QueuedMessage> batch;
  {
    std::lock_guard lock(mutex_);
    batch.swap(inbox_);
  }
  queue_.append(batch);  // synced to disk before it is offered to the broker
}

// Delivers through one connection until it is lost or the publisher has stopped. Returns whether
// the connection was ever up.
bool MqttPublisher::deliver(Connection& conn) {
  const int rc = mosquitto_connect(conn.mosq, config_.host.c_str(), config_.port, config_.keepalive_s);
  if (rc != MOSQ_ERR_SUCCESS) return false;
  bool announced = false;
  for (;;) {
    take_inbox();
    if (conn.connected && !announced) {
      const std::string online = "online";
      mosquitto_publish(conn.mosq, nullptr, mqtt_topic(config_, "status").c_str(), static_cast<int>(online.size()),
                        online.data(), kQos, true);
      announced = true;
      connected_ = true;
      plc_io::logger("mqtt")->info("connected to {}:{}; {} message(s) queued", config_.host, config_.port, queue_.size());
    }
    if (conn.connected && conn.inflight_mid < 0 && !queue_.empty()) {
      const QueuedMessage& m = queue_.front();
      int mid = -1;
      if (mosquitto_publish(conn.mosq, &mid, m.topic.c_str(), static_cast<int>(m.payload.size()), m.payload.data(), kQos,
                            m.retain) != MOSQ_ERR_SUCCESS)
        break;
      conn.inflight_mid = mid;
    }
    const int loop_rc = mosquitto_loop(conn.mosq, static_cast<int>(kLoopWait.count()), 1);
    if (conn.acked) {
      queue_.pop_front();
      ++published_;
      conn.acked = false;
      conn.inflight_mid = -1;
    }
    queue_.sync_ack();
    queued_ = queue_.size() + [&] {
      std::lock_guard lock(mutex_);
      return inbox_.size();
    }();
    if (loop_rc != MOSQ_ERR_SUCCESS || conn.lost) break;
    if (stopping_ && (queue_.empty() || Clock::now() >= drain_until_)) {
      mosquitto_disconnect(conn.mosq);
      break;
    }
  }
  connected_ = false;
  return announced;
}

void MqttPublisher::run() {
  auto log = plc_io::logger("mqtt");
  std::chrono::milliseconds backoff(100);
  bool warned = false;
  for (;;) {
    try {
      take_inbox();
      if (stopping_ && (queue_.empty() || Clock::now() >= drain_until_)) break;
      Connection conn(config_);
      if (deliver(conn)) {
        backoff = std::chrono::milliseconds(100);
        warned = false;
        if (!stopping_) log->warn("connection to {}:{} lost; {} message(s) queued", config_.host, config_.port, queue_.size());
        continue;
      }
    } catch (const std::exception& e) {
      log->error("{}", e.what());  // the queue's disk: logged, retried
    }
    if (!warned) log->warn("broker {}:{} not reachable: queueing until it is", config_.host, config_.port);
    warned = true;
    std::unique_lock lock(mutex_);
    wake_.wait_for(lock, backoff, [&] { return stopping_ && Clock::now() >= drain_until_; });
    backoff = std::min(backoff * 2, std::chrono::milliseconds(config_.reconnect_max_ms));
  }
  if (!queue_.empty()) log->warn("stopped with {} message(s) queued: they go out at the next start", queue_.size());
}

}  // namespace cell::services
