// The publisher against a real mosquitto broker (Debian's, started by the test on a free loopback
// port with persistence in a temp folder), heard by a libmosquitto subscriber with a persistent
// session: the simulated line runs in real time, the broker is stopped and started again in the
// middle of the run, and every verdict arrives, in order, once but for the one in flight at the
// restart (QoS 1: at least once; its repeat carries the same number).
#include <doctest/doctest.h>

#include <arpa/inet.h>
#include <mosquitto.h>
#include <netinet/in.h>
#include <pwd.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <fstream>
#include <mutex>
#include <thread>

#include <nlohmann/json.hpp>

#include "cell/app/composition.hpp"
#include "cell/services/live_feed.hpp"

#include "../app/short_run.hpp"  // free_port

extern char** environ;

namespace {

using namespace std::chrono_literals;

bool port_open(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  const bool ok = ::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
  ::close(fd);
  return ok;
}

class Broker {
 public:
  Broker(std::filesystem::path dir, int port) : dir_(std::move(dir)), port_(port) {
    // Run as root, mosquitto drops to its own user, which may not write our temp folder: it stays us.
    const passwd* me = ::getpwuid(::geteuid());
    REQUIRE(me != nullptr);
    std::ofstream(dir_ / "mosquitto.conf") << "user " << me->pw_name << "\n"
                                           << "listener " << port << " 127.0.0.1\nallow_anonymous true\n"
                                           << "persistence true\npersistence_location " << dir_.string() << "/\n"
                                           << "log_dest file " << (dir_ / "broker.log").string() << "\n";
  }
  ~Broker() { stop(); }
  void start() {
    const std::string conf = (dir_ / "mosquitto.conf").string();
    const char* argv[] = {"mosquitto", "-c", conf.c_str(), nullptr};
    REQUIRE_MESSAGE(posix_spawnp(&pid_, "mosquitto", nullptr, nullptr, const_cast<char**>(argv), environ) == 0,
                    "mosquitto not found: scripts/setup.sh installs it");
    for (int i = 0; i < 100 && !port_open(port_); ++i) std::this_thread::sleep_for(50ms);
    REQUIRE_MESSAGE(port_open(port_), "mosquitto did not listen on port ", port_);
  }
  void stop() {
    if (pid_ <= 0) return;
    ::kill(pid_, SIGTERM);  // a restart: the broker saves its sessions and stops
    ::waitpid(pid_, nullptr, 0);
    pid_ = -1;
  }

 private:
  std::filesystem::path dir_;
  int port_;
  pid_t pid_ = -1;
};

// A subscriber whose session (and QoS 1 subscription) the broker keeps while it is away.
struct Subscriber {
  mosquitto* mosq = nullptr;
  std::mutex mutex;
  std::vector<nlohmann::json> verdicts;
  std::vector<std::string> statuses;

  Subscriber(int port, const std::string& topic_root) {
    mosq = mosquitto_new("test-subscriber", false, this);
    mosquitto_connect_callback_set(mosq, [](mosquitto* m, void* self, int rc) {
      if (rc == 0) mosquitto_subscribe(m, nullptr, static_cast<Subscriber*>(self)->root.c_str(), 1);
    });
    mosquitto_message_callback_set(mosq, [](mosquitto*, void* self, const mosquitto_message* msg) {
      auto* s = static_cast<Subscriber*>(self);
      const std::string topic = msg->topic, payload(static_cast<const char*>(msg->payload), static_cast<std::size_t>(msg->payloadlen));
      std::lock_guard lock(s->mutex);
      if (topic.ends_with("/verdict")) s->verdicts.push_back(nlohmann::json::parse(payload));
      if (topic.ends_with("/status")) s->statuses.push_back(payload);
    });
    root = topic_root + "/#";
    mosquitto_reconnect_delay_set(mosq, 1, 1, false);
    REQUIRE(mosquitto_connect(mosq, "127.0.0.1", port, 5) == MOSQ_ERR_SUCCESS);
    REQUIRE(mosquitto_loop_start(mosq) == MOSQ_ERR_SUCCESS);
  }
  ~Subscriber() {
    mosquitto_disconnect(mosq);
    mosquitto_loop_stop(mosq, false);
    mosquitto_destroy(mosq);
  }
  std::uint64_t last_n() {  // the number of the latest verdict heard (0: none)
    std::lock_guard lock(mutex);
    return verdicts.empty() ? 0 : verdicts.back()["n"].get<std::uint64_t>();
  }
  std::string root;
};

}  // namespace

TEST_CASE("every verdict reaches the broker's subscriber in order, none lost, at most the one in flight repeated, across a broker restart mid-run") {
  mosquitto_lib_init();
  const auto dir = std::filesystem::temp_directory_path() / ("cell-mqtt-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const int port = free_port();
  Broker broker(dir, port);
  broker.start();
  Subscriber sub(port, "cell/line7/mqtt-test");
  std::this_thread::sleep_for(300ms);  // subscribed before the first verdict

  cell::app::LineConfig c;
  c.name = "mqtt-test";
  c.recipe_library = std::filesystem::path(CELL_SOURCE_DIR) / "recipes/products";
  c.clock = cell::app::ClockKind::wall;
  c.sim.products = {"gear"};
  c.sim.parts = 50;
  c.sim.speed_mm_s = 200;
  c.mqtt = true;
  c.mqtt_config.port = port;
  c.mqtt_config.line = "line7";
  c.mqtt_config.queue_dir = dir / "queue";
  c.mqtt_config.counters_interval_s = 0.5;
  c.mqtt_config.reconnect_max_ms = 200;

  // Once a dozen verdicts are out, the broker goes away for a while and comes back.
  std::atomic<bool> restart{false};
  cell::app::RunHooks hooks;
  hooks.each_cycle = [&](cell::line::CellLoop& loop) {
    if (loop.counters().parts >= 12) restart = true;
  };
  std::int64_t down_ms = 0, up_ms = 0;
  std::thread restarter([&] {
    while (!restart) std::this_thread::sleep_for(10ms);
    broker.stop();
    down_ms = cell::services::unix_ms_now();
    std::this_thread::sleep_for(2500ms);  // verdicts keep coming: they wait in the queue
    up_ms = cell::services::unix_ms_now();
    broker.start();
  });
  const cell::app::RunResult r = cell::app::run_line(c, hooks);
  restarter.join();
  std::uint64_t given = 0;
  for (const auto& t : r.tables) given += t.counters.parts;
  REQUIRE(given > 20);
  // The publisher drained what it could before run_line returned; the subscriber may lag a little.
  for (int i = 0; i < 200 && sub.last_n() < given; ++i) std::this_thread::sleep_for(50ms);

  std::lock_guard lock(sub.mutex);
  // QoS 1 is at least once: the message in flight when the broker went away may come twice (its
  // acknowledgement was lost with the connection). A repeat is the same `n` right after itself;
  // at most one per restart. Without the repeats, every verdict once, in order.
  std::vector<nlohmann::json> once;
  std::size_t repeats = 0;
  for (const auto& v : sub.verdicts) {
    if (!once.empty() && v["n"] == once.back()["n"]) {
      ++repeats;
      CHECK(v == once.back());
      continue;
    }
    once.push_back(v);
  }
  CHECK(repeats <= 1);
  REQUIRE(once.size() == given);
  std::size_t during_outage = 0;
  for (std::size_t i = 0; i < once.size(); ++i) {
    INFO("message " << i << ": " << once[i].dump());
    CHECK(once[i]["n"].get<std::uint64_t>() == i + 1);
    CHECK(once[i]["cell"] == "mqtt-test");
    const auto t = once[i]["time_unix_ms"].get<std::int64_t>();
    if (t >= down_ms && t < up_ms) ++during_outage;
  }
  INFO("verdicts given while the broker was down: " << during_outage);
  CHECK(during_outage >= 3);  // the restart really fell in the middle of the run
  CHECK(std::count(sub.statuses.begin(), sub.statuses.end(), "online") >= 2);  // announced on each connection
  std::filesystem::remove_all(dir);
}
