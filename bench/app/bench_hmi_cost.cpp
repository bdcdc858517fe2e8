// What serving the operator's screen costs the cell process in CPU and memory: `cell run` on the
// simulated line in real time (gears at 200 mm/s, records kept), once without the HMI (the
// baseline) and once with it and one client polling as the live page does (the status once a
// second, the drawn frame every 200 ms; /metrics once a second, as a scraper), alternated in one
// run. The client runs in this process, so its own work is not counted: the cell's CPU time comes
// from /proc/PID/stat over a measured window after a warm-up, its memory from /proc/PID/status.
//
//   bench_hmi_cost [--cell PATH] [--seconds S] [--rounds R]   (run from the repository: recipes/products)
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <httplib.h>
#include <nlohmann/json.hpp>

#include "app/short_run.hpp"  // free_port(), as the tests ask for one

extern char** environ;

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// The process's user + system CPU seconds (fields 14 and 15 of /proc/PID/stat, after the name).
double cpu_s(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::istringstream rest(all.substr(all.rfind(')') + 2));
  std::string field;
  double utime = 0, stime = 0;
  for (int i = 3; i <= 15 && rest >> field; ++i) {
    if (i == 14) utime = std::stod(field);
    if (i == 15) stime = std::stod(field);
  }
  return (utime + stime) / static_cast<double>(::sysconf(_SC_CLK_TCK));
}

// A /proc/PID/status line in kB (VmRSS, VmHWM).
double status_kb(pid_t pid, const std::string& key) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(in, line);)
    if (line.rfind(key + ":", 0) == 0) return std::stod(line.substr(key.size() + 1));
  return 0;
}

struct Window {
  double cpu_percent = 0, rss_mib = 0, peak_rss_mib = 0;
  std::uint64_t requests = 0, failures = 0;
};

// The live page's polling, until `stop`.
void poll(int port, const std::atomic<bool>& stop, std::atomic<std::uint64_t>& requests, std::atomic<std::uint64_t>& failures) {
  httplib::Client cli("127.0.0.1", port);
  cli.set_connection_timeout(1, 0);
  cli.set_read_timeout(2, 0);
  cli.set_keep_alive(true);
  bool listening = false;  // refusals before the server's first answer are its start-up, not failures
  for (int tick = 0; !stop; ++tick) {
    const auto next = Clock::now() + std::chrono::milliseconds(200);
    std::vector<const char*> paths{"/api/frame.jpg"};
    if (tick % 5 == 0) paths.insert(paths.end(), {"/api/status", "/metrics"});
    for (const char* path : paths) {
      auto r = cli.Get(path);
      const bool ok = r && (r->status == 200 || r->status == 404);  // 404: no frame drawn yet
      listening = listening || ok;
      if (!listening) continue;
      ++requests;
      if (!ok) ++failures;
    }
    std::this_thread::sleep_until(next);
  }
}

Window run_cell(const std::string& cell, const fs::path& work, bool hmi, double seconds) {
  const int port = free_port();
  const fs::path line = work / (hmi ? "with-hmi.yaml" : "without-hmi.yaml");
  fs::remove_all(work / (hmi ? "with" : "without"));
  fs::create_directories(work / (hmi ? "with" : "without"));
  std::ofstream(line) << "line:\n  name: bench-hmi-cost\n"
                      << "records:\n  db: " << (work / (hmi ? "with" : "without") / "records.db").string() << "\n"
                      << "hmi:\n  enabled: " << (hmi ? "true" : "false") << "\n  port: " << port << "\n"
                      << "loop:\n  clock: wall\n"
                      << "sim:\n  products: [gear]\n  parts: 100000\n  speed_mm_s: 200\n";
  const std::string log = (work / (hmi ? "with.log" : "without.log")).string();
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 2, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  std::vector<std::string> args{cell, "run", "--line", line.string()};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  if (posix_spawn(&pid, cell.c_str(), &actions, nullptr, argv.data(), environ) != 0) {
    std::cerr << "bench_hmi_cost: cannot start " << cell << "\n";
    std::exit(2);
  }
  posix_spawn_file_actions_destroy(&actions);
  std::atomic<bool> stop{false};
  std::atomic<std::uint64_t> requests{0}, failures{0};
  std::thread client;
  if (hmi) client = std::thread(poll, port, std::cref(stop), std::ref(requests), std::ref(failures));
  // Warm-up: the recipes loaded, the records open, the first parts in view.
  std::this_thread::sleep_for(std::chrono::seconds(4));
  const double cpu0 = cpu_s(pid);
  const auto t0 = Clock::now();
  const std::uint64_t req0 = requests;
  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
  Window w;
  w.cpu_percent = 100.0 * (cpu_s(pid) - cpu0) / std::chrono::duration<double>(Clock::now() - t0).count();
  w.rss_mib = status_kb(pid, "VmRSS") / 1024.0;
  w.peak_rss_mib = status_kb(pid, "VmHWM") / 1024.0;
  w.requests = requests - req0;
  stop = true;
  if (client.joinable()) client.join();
  w.failures = failures;
  ::kill(pid, SIGTERM);
  int status = 0;
  ::waitpid(pid, &status, 0);
  // 3: the truth's scoring counts the parts the stop left unjudged (docs/truth.md); still a clean end.
  if (!WIFEXITED(status) || (WEXITSTATUS(status) != 0 && WEXITSTATUS(status) != 3)) {
    std::cerr << "bench_hmi_cost: cell run ended badly (see " << log << ")\n";
    std::exit(2);
  }
  return w;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  std::string cell = CELL_BINARY;
  double seconds = 15;
  int rounds = 2;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--cell") cell = argv[i + 1];
    else if (a == "--seconds") seconds = std::atof(argv[i + 1]);
    else if (a == "--rounds") rounds = std::atoi(argv[i + 1]);
  }
  const fs::path work = fs::temp_directory_path() / ("bench-hmi-cost-" + std::to_string(::getpid()));
  fs::create_directories(work);
  nlohmann::json runs = nlohmann::json::array();
  std::vector<double> cpu_without, cpu_with, rss_without, rss_with;
  std::uint64_t failures = 0;
  for (int r = 0; r < rounds; ++r) {
    for (const bool hmi : {false, true}) {
      const Window w = run_cell(cell, work, hmi, seconds);
      (hmi ? cpu_with : cpu_without).push_back(w.cpu_percent);
      (hmi ? rss_with : rss_without).push_back(w.rss_mib);
      failures += w.failures;
      runs.push_back({{"hmi", hmi}, {"cpu_percent", w.cpu_percent}, {"rss_mib", w.rss_mib},
                      {"peak_rss_mib", w.peak_rss_mib}, {"requests", w.requests}});
    }
  }
  fs::remove_all(work);
  const double cw = median(cpu_without), cc = median(cpu_with);
  nlohmann::json j{{"seconds_measured", seconds}, {"rounds", rounds}, {"runs", runs},
                   {"cpu_percent_without_hmi", cw}, {"cpu_percent_with_hmi", cc}, {"cpu_cost_percent_points", cc - cw},
                   {"rss_mib_without_hmi", median(rss_without)}, {"rss_mib_with_hmi", median(rss_with)},
                   {"rss_cost_mib", median(rss_with) - median(rss_without)}, {"client_failed_requests", failures},
                   {"cpu_percent_is_of_one_core", true}};
  std::cout << j.dump(2) << std::endl;
  return failures == 0 ? 0 : 1;
}
