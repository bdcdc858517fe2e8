// What the operator's screen costs the frame loop: the simulated line run as fast as the CPU
// allows (virtual time), without the HMI and then with it serving 10 clients that each poll, once
// a second, what a browser's live page asks (the status, the drawn frame, and /metrics, the way a
// Prometheus scraper does). The baseline is the same run without the HMI, in the same process,
// alternated. Then the live view's latency in real time: how old the drawn frame is (since its
// exposure, on the wall clock) when it has reached a client, p50 and p99.
//
//   bench_hmi [--parts N] [--rounds R] [--latency-s S]   (run from the repository: recipes/products)
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <iostream>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <httplib.h>
#include <nlohmann/json.hpp>

#include "app/short_run.hpp"  // free_port(), as the tests ask for one
#include "cell/app/composition.hpp"
#include "cell/services/live_feed.hpp"

using namespace cell;

namespace {

app::LineConfig bench_line(int parts, bool hmi, int port, bool wall) {
  app::LineConfig c;
  c.name = "bench-hmi";
  c.recipe_library = "recipes/products";
  c.clock = wall ? app::ClockKind::wall : app::ClockKind::virtual_time;
  c.sim.products = {"gear"};
  c.sim.parts = parts;
  c.sim.speed_mm_s = wall ? 200 : 400;
  c.hmi = hmi;
  c.web.port = port;
  c.linger_s = 0;
  return c;
}

// Ten clients, each polling once a second until `stop`; each frame's age when it arrived is kept.
struct Browsers {
  std::atomic<bool> stop{false};
  std::atomic<std::uint64_t> requests{0}, failures{0};
  std::mutex mutex;
  std::vector<double> frame_age_ms;
  std::vector<std::thread> threads;

  Browsers(int port, int n) {
    for (int i = 0; i < n; ++i)
      threads.emplace_back([this, port, i] {
        httplib::Client cli("127.0.0.1", port);
        cli.set_connection_timeout(1, 0);
        cli.set_read_timeout(2, 0);
        cli.set_keep_alive(true);
        std::this_thread::sleep_for(std::chrono::milliseconds(100 * i));  // spread over the second
        while (!stop) {
          const auto next = std::chrono::steady_clock::now() + std::chrono::seconds(1);
          for (const char* path : {"/api/status", "/api/frame.jpg", "/metrics"}) {
            auto r = cli.Get(path);
            ++requests;
            if (!r || (r->status != 200 && r->status != 404)) {
              ++failures;
              continue;
            }
            if (std::string(path) == "/api/frame.jpg" && r->status == 200 && r->has_header("X-Capture-Unix-Ms")) {
              const double age = static_cast<double>(services::unix_ms_now() - std::stoll(r->get_header_value("X-Capture-Unix-Ms")));
              std::lock_guard lock(mutex);
              frame_age_ms.push_back(age);
            }
          }
          while (!stop && std::chrono::steady_clock::now() < next) std::this_thread::sleep_for(std::chrono::milliseconds(20));
        }
      });
  }
  ~Browsers() {
    stop = true;
    for (auto& t : threads) t.join();
  }
};

double frames_per_s(const app::RunResult& r) {
  std::uint64_t frames = 0;
  for (const auto& t : r.tables) frames += t.counters.frames;
  return static_cast<double>(frames) / r.elapsed_s;
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(p * static_cast<double>(v.size() - 1))];
}

double median(std::vector<double> v) { return percentile(std::move(v), 0.5); }

}  // namespace

int main(int argc, char** argv) {
  int parts = 300, rounds = 3;
  double latency_s = 20;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--parts") parts = std::atoi(argv[i + 1]);
    else if (a == "--rounds") rounds = std::atoi(argv[i + 1]);
    else if (a == "--latency-s") latency_s = std::atof(argv[i + 1]);
  }
  std::vector<double> without, with;
  std::uint64_t requests = 0, failures = 0;
  for (int r = 0; r < rounds; ++r) {
    without.push_back(frames_per_s(app::run_line(bench_line(parts, false, 0, false), {})));
    const int port = free_port();
    app::RunHooks hooks;
    std::unique_ptr<Browsers> browsers;
    // The clients start once the server listens (the first cycle), and stop with the run.
    hooks.each_cycle = [&](line::CellLoop&) {
      if (!browsers) browsers = std::make_unique<Browsers>(port, 10);
    };
    const app::RunResult res = app::run_line(bench_line(parts, true, port, false), hooks);
    if (browsers) {
      requests += browsers->requests;
      failures += browsers->failures;
    }
    browsers.reset();
    with.push_back(frames_per_s(res));
  }
  // The live view in real time: 10 clients on the running line.
  std::vector<double> ages;
  // The rounds' failures include the requests each client had in flight or made while a short
  // run's server shut down at its end; the live phase counts only while the line still runs.
  std::uint64_t live_requests = 0, live_failures = 0;
  {
    const int port = free_port();
    app::RunHooks hooks;
    std::unique_ptr<Browsers> browsers;
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(latency_s);
    std::atomic<bool> stop{false};
    hooks.stop = &stop;
    hooks.each_cycle = [&](line::CellLoop&) {
      if (!browsers) browsers = std::make_unique<Browsers>(port, 10);
      if (std::chrono::steady_clock::now() > until && !stop) {
        browsers->stop = true;  // the clients stop before the server does
        live_requests = browsers->requests;
        live_failures = browsers->failures;
        stop = true;
      }
    };
    app::run_line(bench_line(100000, true, port, true), hooks);
    if (browsers) {
      browsers->stop = true;
      std::lock_guard lock(browsers->mutex);
      ages = browsers->frame_age_ms;
    }
    browsers.reset();
  }
  const double a = median(without), b = median(with);
  nlohmann::json j{{"parts_per_run", parts}, {"rounds", rounds}, {"clients", 10},
                   {"loop_frames_per_s_without_hmi", without}, {"loop_frames_per_s_with_hmi", with},
                   {"median_without", a}, {"median_with", b}, {"throughput_cost_percent", 100.0 * (a - b) / a},
                   {"hmi_requests", requests}, {"hmi_failed_requests", failures},
                   {"live_requests", live_requests}, {"live_failed_requests", live_failures},
                   {"live_frame_age_ms_p50", percentile(ages, 0.5)}, {"live_frame_age_ms_p90", percentile(ages, 0.9)},
                   {"live_frame_age_ms_p99", percentile(ages, 0.99)}, {"live_frame_age_ms_max", percentile(ages, 1.0)},
                   {"live_frame_samples", ages.size()}, {"hmi_frame_interval_ms", app::LineConfig{}.hmi_frame_interval_ms}};
  std::cout << j.dump(2) << std::endl;
  return 0;
}
