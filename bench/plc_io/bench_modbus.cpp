// Benchmarks for the PLC side. Prints one JSON object:
// - modbus: read latency (p50/p99/max) of 16 clients polling the whole input block at 100 Hz while
//   the simulated line runs flat out (virtual time, gears), and the line's frame throughput with
//   and without the clients, measured in alternating rounds of about 1 s in the same run
//   (medians), plus the server thread's CPU time (what the line loses when the cores are
//   saturated; robust on a shared machine). The server is not wired into the line yet, so a
//   publisher thread plays the wired cell: publish + take_commands at 1 kHz, in both conditions.
// - actuation: the real-time actuation thread's lateness distribution (absolute-time sleeps),
//   idle and while the simulated line runs, through a no-op output and through a Modbus coil to
//   a libmodbus peer on loopback (lateness measured at the peer).
// - host_stalls: what the machine itself takes from a thread that never sleeps. One thread at
//   SCHED_FIFO 80 (the actuation's priority) spins on the cell's clock, in bursts, for BENCH_STALL_S
//   seconds (10, half of it spinning) and records every gap between two consecutive reads: a gap is time the CPU was taken from
//   it (a hypervisor holding the virtual CPU, an interrupt storm, SMIs), which no scheduling
//   inside the machine can prevent. A pulse due in such a gap goes out late by up to the gap.
// Usage: bench_plc_io [rounds] (default 6 rounds of 1 s with and 1 s without clients);
// BENCH_SERVER_PRIORITY=n runs the server thread at SCHED_FIFO n.
#include <arpa/inet.h>
#include <pthread.h>
#include <sched.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "cell/app/sim_run.hpp"
#include "plc_io/actuator.hpp"
#include "plc_io/modbus_coil_reject_output.hpp"
#include "plc_io/modbus_server.hpp"

using namespace plc_io;
using steady = std::chrono::steady_clock;

namespace {

struct Dist {
  std::vector<double> v;
  double pct(double p) {
    if (v.empty()) return 0;
    std::sort(v.begin(), v.end());
    return v[std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size())))];
  }
  std::string json() {
    char b[200];
    std::snprintf(b, sizeof b, "{\"n\": %zu, \"p50\": %.4f, \"p99\": %.4f, \"max\": %.4f}", v.size(), pct(0.5),
                  pct(0.99), v.empty() ? 0.0 : *std::max_element(v.begin(), v.end()));
    return b;
  }
};

// CPU seconds used so far by this process's thread called `name` (from /proc/self/task).
double thread_cpu_s(const char* name) {
  for (const auto& e : std::filesystem::directory_iterator("/proc/self/task")) {
    std::ifstream comm(e.path() / "comm");
    std::string n;
    std::getline(comm, n);
    if (n != name) continue;
    std::ifstream st(e.path() / "stat");
    std::string line;
    std::getline(st, line);
    std::istringstream rest(line.substr(line.rfind(')') + 2));
    std::string field;
    long long utime = 0, stime = 0;
    for (int i = 3; i <= 15 && rest >> field; ++i) {
      if (i == 14) utime = std::stoll(field);
      if (i == 15) stime = std::stoll(field);
    }
    return static_cast<double>(utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
  }
  return 0;
}

// The simulated line flat out under virtual time: `parts` gears; returns frames per wall second.
double run_sim_line(int parts) {
  cell::app::SimRunOptions o;
  o.parts = parts;
  o.product = "gears";
  const auto r = cell::app::run_simulated_line(o, false);
  std::uint64_t frames = 0;
  for (const auto& t : r.tables) frames += t.counters.frames;
  return static_cast<double>(frames) / std::max(r.elapsed_s, 1e-9);
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

int connect_loopback(std::uint16_t port) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_port = htons(port);
  sa.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<sockaddr*>(&sa), sizeof sa) != 0) std::abort();
  const int on = 1;
  setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &on, sizeof on);
  return fd;
}

// One PLC: reads input 0..55 every 10 ms (absolute schedule), records each round trip in ms.
void poller(std::uint16_t port, std::atomic<bool>& stop, std::atomic<bool>& active, Dist& out, std::mutex& m) {
  const int fd = connect_loopback(port);
  std::vector<double> mine;
  std::uint8_t req[12] = {0, 0, 0, 0, 0, 6, 1, 4, 0, 0, 0, 56};
  std::uint8_t buf[512];
  auto next = steady::now();
  for (std::uint16_t tid = 0; !stop; ++tid) {
    next += std::chrono::milliseconds(10);
    std::this_thread::sleep_until(next);
    if (!active) continue;
    req[0] = static_cast<std::uint8_t>(tid >> 8);
    req[1] = static_cast<std::uint8_t>(tid);
    const auto t0 = steady::now();
    if (send(fd, req, sizeof req, MSG_NOSIGNAL) != sizeof req) break;
    std::size_t got = 0;
    while (got < 121) {
      const ssize_t n = recv(fd, buf + got, sizeof buf - got, 0);
      if (n <= 0) break;
      got += static_cast<std::size_t>(n);
    }
    if (got != 121) break;
    mine.push_back(std::chrono::duration<double, std::milli>(steady::now() - t0).count());
  }
  close(fd);
  std::lock_guard lock(m);
  out.v.insert(out.v.end(), mine.begin(), mine.end());
}

// CPU time stolen by the hypervisor (and all CPU time), in jiffies, from /proc/stat.
std::pair<long long, long long> steal_and_total() {
  FILE* f = std::fopen("/proc/stat", "r");
  long long v[8] = {};
  if (f) {
    if (std::fscanf(f, "cpu %lld %lld %lld %lld %lld %lld %lld %lld", &v[0], &v[1], &v[2], &v[3], &v[4], &v[5],
                    &v[6], &v[7]) != 8) v[7] = 0;
    std::fclose(f);
  }
  long long total = 0;
  for (long long x : v) total += x;
  return {v[7], total};
}

struct NullOutput final : RejectOutput {
  std::string name() const override { return "null"; }
  IoStatus open() override { return {}; }
  void close() override {}
  IoStatus pulse(TimeNs, TimeNs) override { return {}; }
};

// The peer: a libmodbus server recording when each coil-on write arrives (ms on `clock`).
struct Peer {
  modbus_t* ctx = modbus_new_tcp("127.0.0.1", 0);
  modbus_mapping_t* map = modbus_mapping_new(16, 0, 0, 0);
  int listen_fd = modbus_tcp_listen(ctx, 1);
  std::uint16_t port = 0;
  std::vector<TimeNs> on_times;
  std::thread t;
  explicit Peer(const Clock& clock) {
    sockaddr_in sa{};
    socklen_t len = sizeof sa;
    getsockname(listen_fd, reinterpret_cast<sockaddr*>(&sa), &len);
    port = ntohs(sa.sin_port);
    t = std::thread([this, &clock] {
      int fd = listen_fd;
      if (modbus_tcp_accept(ctx, &fd) < 0) return;
      std::uint8_t q[MODBUS_TCP_MAX_ADU_LENGTH];
      for (;;) {
        const int n = modbus_receive(ctx, q);
        if (n < 0) break;
        if (n > 0 && q[7] == 5 && q[10] == 0xFF) on_times.push_back(clock.now());
        if (n > 0) modbus_reply(ctx, q, n, map);
      }
    });
  }
  ~Peer() {
    t.join();
    close(listen_fd);
    modbus_mapping_free(map);
    modbus_free(ctx);
  }
};

std::string lateness(bool through_modbus, bool loaded) {
  SteadyClock clock;
  bool fifo = false;
  const auto steal0 = steal_and_total();
  ActuatorConfig ac;
  ac.pulse_ns = ns_from_ms(1);
  Dist d;
  std::thread load;
  std::atomic<bool> loading{loaded};
  if (loaded) load = std::thread([&] { while (loading) run_sim_line(10); });
  constexpr int pulses = 400;
  std::vector<TimeNs> due;
  {
    std::unique_ptr<Peer> peer;
    std::unique_ptr<RejectOutput> out;
    if (through_modbus) {
      peer = std::make_unique<Peer>(clock);
      ModbusCoilConfig c;
      c.link.port = peer->port;
      c.link.response_timeout_ns = ns_from_ms(500);
      out = std::make_unique<ModbusCoilRejectOutput>(c, clock);
    } else {
      out = std::make_unique<NullOutput>();
    }
    if (!out->open().ok()) std::abort();
    Actuator act(*out, clock, ac);
    act.start();
    fifo = act.realtime();
    const TimeNs t0 = clock.now() + ns_from_ms(50);
    for (int i = 0; i < pulses; ++i) {
      due.push_back(t0 + ns_from_ms(5.0 * i + 0.37 * (i % 7)));
      act.schedule_at_time(due.back(), static_cast<std::uint32_t>(i));
    }
    while (act.pending() > 0) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    act.stop();
    if (through_modbus) {
      out->close();
      for (std::size_t i = 0; i < peer->on_times.size() && i < due.size(); ++i)
        d.v.push_back(ms_from_ns(peer->on_times[i] - due[i]));
    } else {
      for (const auto& f : act.take_fired()) d.v.push_back(ms_from_ns(f.lateness()));
    }
  }
  loading = false;
  if (load.joinable()) load.join();
  const auto steal1 = steal_and_total();
  const double steal_pct = 100.0 * static_cast<double>(steal1.first - steal0.first) /
                           static_cast<double>(std::max(1LL, steal1.second - steal0.second));
  auto j = d.json();
  j.pop_back();
  char extra[96];
  std::snprintf(extra, sizeof extra, ", \"sched_fifo\": %s, \"cpu_steal_pct\": %.1f}", fifo ? "true" : "false", steal_pct);
  return j + extra;
}

// Gaps in a spin at the actuation's priority (see the header): count over thresholds and the worst.
// The thread spins in 2 ms bursts with 2 ms sleeps between them, as the actuation spins only before
// a pulse: a thread spinning without a break at SCHED_FIFO is throttled by the kernel (it leaves
// non-real-time tasks sched_rt_runtime_us of each sched_rt_period_us: 50 ms a second by default),
// which would be counted as the machine's stalls.
std::string host_stalls(double seconds) {
  std::atomic<bool> fifo{false};
  std::vector<double> gaps_ms;  // every gap over 50 us
  double spun_s = 0.0;
  std::thread t([&] {
    sched_param sp{};
    sp.sched_priority = 80;
    fifo = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
    gaps_ms.reserve(100'000);
    SteadyClock clock;
    const TimeNs end = clock.now() + ns_from_s(seconds), burst = ns_from_ms(2.0);
    for (TimeNs start = clock.now(); start < end; start = clock.now()) {
      TimeNs prev = start, now = start;
      for (; now - start < burst; prev = now) {
        now = clock.now();
        if (now - prev > 50'000) gaps_ms.push_back(ms_from_ns(now - prev));
      }
      spun_s += s_from_ns(now - start);
      clock.sleep_until(now + burst);
    }
  });
  t.join();
  auto over = [&](double ms) { return std::count_if(gaps_ms.begin(), gaps_ms.end(), [ms](double g) { return g > ms; }); };
  const double worst = gaps_ms.empty() ? 0.0 : *std::max_element(gaps_ms.begin(), gaps_ms.end());
  char out[320];
  std::snprintf(out, sizeof out,
                "{\"seconds_spun\": %.1f, \"sched_fifo\": %s, \"gaps_over_0.05_ms\": %zu, \"over_0.15_ms\": %td, "
                "\"over_1_ms\": %td, \"over_5_ms\": %td, \"max_ms\": %.3f}",
                spun_s, fifo ? "true" : "false", gaps_ms.size(), over(0.15), over(1.0), over(5.0), worst);
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  const int rounds = argc > 1 ? std::atoi(argv[1]) : 6;
  SteadyClock clock;
  ModbusServerConfig cfg;
  cfg.port = 0;
  cfg.max_connections_per_address = 16;  // the 16 pollers all come from 127.0.0.1
  if (const char* p = std::getenv("BENCH_SERVER_PRIORITY")) cfg.thread_priority = std::atoi(p);
  ModbusServer server(cfg, clock);
  if (const auto st = server.start(); !st.ok()) {
    std::fprintf(stderr, "%s\n", st.message.c_str());
    return 1;
  }
  std::atomic<bool> stop{false}, active{false};
  Dist latency;
  std::mutex m;
  std::vector<std::thread> clients;
  for (int i = 0; i < 16; ++i) clients.emplace_back([&] { poller(server.port(), stop, active, latency, m); });
  std::thread publisher([&] {  // the wired cell's side of the server
    CellSnapshot snap;
    while (!stop) {
      ++snap.counters.total;
      InspectionResult r;
      r.sequence = ++snap.sequence;
      server.publish(snap, std::span(&r, 1));
      (void)server.take_commands();
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  });
  // Parts per round for about one second of line.
  const auto t_cal = steady::now();
  (void)run_sim_line(10);
  const double s_per_part = std::chrono::duration<double>(steady::now() - t_cal).count() / 10;
  const int parts = std::max(5, static_cast<int>(1.0 / s_per_part));
  std::vector<double> without, with;
  double cpu_without = 0, cpu_with = 0;
  for (int r = 0; r < rounds; ++r) {
    active = false;
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
    double c0 = thread_cpu_s("modbus-server");
    without.push_back(run_sim_line(parts));
    cpu_without += thread_cpu_s("modbus-server") - c0;
    active = true;
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
    c0 = thread_cpu_s("modbus-server");
    with.push_back(run_sim_line(parts));
    cpu_with += thread_cpu_s("modbus-server") - c0;
  }
  stop = true;
  for (auto& c : clients) c.join();
  publisher.join();
  server.stop();
  const double fps_without = median(without), fps_with = median(with);
  std::printf("{\n  \"modbus\": {\"clients\": 16, \"poll_hz\": 100, \"registers_per_read\": 56, \"server_priority\": %d,\n",
              cfg.thread_priority);
  std::printf("    \"read_latency_ms\": %s,\n", latency.json().c_str());
  std::printf("    \"rounds\": %d, \"parts_per_round\": %d, \"line_fps_without_clients_median\": %.1f,\n", rounds,
              parts, fps_without);
  std::printf("    \"line_fps_with_clients_median\": %.1f,\n", fps_with);
  std::printf("    \"throughput_loss_pct\": %.2f,\n", 100.0 * (1.0 - fps_with / fps_without));
  std::printf("    \"server_thread_cpu_pct_of_one_core\": {\"without_clients\": %.2f, \"with_16_clients\": %.2f}},\n",
              100.0 * cpu_without / rounds, 100.0 * cpu_with / rounds);
  std::printf("  \"actuation_lateness_ms\": {\n");
  std::printf("    \"null_output_idle\": %s,\n", lateness(false, false).c_str());
  std::printf("    \"null_output_line_running\": %s,\n", lateness(false, true).c_str());
  std::printf("    \"modbus_coil_at_peer_idle\": %s,\n", lateness(true, false).c_str());
  std::printf("    \"modbus_coil_at_peer_line_running\": %s},\n", lateness(true, true).c_str());
  const char* stall_s = std::getenv("BENCH_STALL_S");
  std::printf("  \"host_stalls\": %s\n}\n", host_stalls(stall_s ? std::atof(stall_s) : 10.0).c_str());
  return 0;
}
