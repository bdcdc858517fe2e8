// `cell run` on a line file whose camera is Aravis (arv-fake-gv-camera-0.8 -i 127.0.0.1, a separate
// process), whose belt is a configured speed and which has no reject arm, serving the PLC's map on
// loopback; the PLC here is libmodbus's client. The camera is absent when the cell starts, then
// comes; it is killed and restarted twice while the cell runs in real time. Each time the cell goes
// to its safe state (status bit 13) with fault code 4, counted on the map, and comes back by itself,
// without being restarted. The times from the kill to the safe state, from the restart to the
// first frames and to normal operation are printed (the figures of docs and issue notes; the test
// asserts what happens, not how fast).
//
// The test process first moves itself into a private network namespace with only loopback up; the
// cell and the camera, its children, inherit it. Without the privilege it says "SKIPPED: ...".
#include <doctest/doctest.h>

#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <functional>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "../app/short_run.hpp"
#include "aravis_test_network.hpp"
#include "plc_reader.hpp"

using namespace camera_tests;
using plc_io::FaultCode;
using plc_io::StatusBit;
using std::chrono::milliseconds;
using std::chrono::system_clock;

namespace {

constexpr const char* kSerial = "CELLK1";
constexpr double kFrameRateHz = 20.0;
constexpr double kBeltMmS = 100.0;
// The watchdog: not the default three frame periods (150 ms), which a 2-core test machine running
// other tests beside this one can starve the fake camera's process past, and the test is about
// the camera dying, not about how short a silence the cell notices.
constexpr double kWatchdogMs = 1000.0;

std::string find_in_path(const std::string& program) {
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path ? path : "/usr/bin:/bin");
  for (std::string dir; std::getline(dirs, dir, ':');)
    if (::access((dir + "/" + program).c_str(), X_OK) == 0) return dir + "/" + program;
  return {};
}

// A child process, killed for good when the test ends (even if the test crashes).
class Child {
 public:
  Child(std::vector<std::string> args, const std::string& out_file = "", const std::string& err_file = "")
      : args_(std::move(args)), out_(out_file), err_(err_file) {
    start();
  }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;
  ~Child() { kill(SIGKILL); }

  void start() {
    std::vector<char*> argv;
    for (std::string& a : args_) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_ = ::fork();
    REQUIRE_MESSAGE(pid_ >= 0, "fork: " << std::strerror(errno));
    if (pid_ == 0) {
      ::prctl(PR_SET_PDEATHSIG, SIGKILL);
      if (!out_.empty()) std::freopen(out_.c_str(), "w", stdout);
      if (!err_.empty()) std::freopen(err_.c_str(), "w", stderr);
      ::execv(argv[0], argv.data());
      ::_exit(127);
    }
  }
  // Signals the child and waits for it; its exit status, or -1 when it was not running.
  int kill(int signal) {
    if (pid_ <= 0) return -1;
    ::kill(pid_, signal);
    int status = 0;
    ::waitpid(pid_, &status, 0);
    pid_ = -1;
    return status;
  }
  bool running() const { return pid_ > 0 && ::waitpid(pid_, nullptr, WNOHANG) == 0; }

 private:
  std::vector<std::string> args_;
  std::string out_, err_;
  pid_t pid_ = -1;
};

std::filesystem::path temp_dir() {
  char dir[] = "/tmp/cell-camera-loss-XXXXXX";
  REQUIRE(::mkdtemp(dir) != nullptr);
  return dir;
}

std::string line_file(int port) {
  return fmt::format(R"(line:
  name: gige-loss
camera:
  kind: aravis
  id: Aravis-Fake-{}
  width_px: 640
  height_px: 480
  frame_rate_hz: {}
  timeout_ms: {}
recipes:
  library: {}/recipes/products
  active: gear20
reject_output:
  kind: none
confirm_input:
  kind: none
encoder:
  kind: configured_speed
  speed_mm_s: {}
plc:
  enabled: true
  port: {}
)", kSerial, kFrameRateHz, kWatchdogMs, CELL_SOURCE_DIR, kBeltMmS, port);
}

double ms_since(system_clock::time_point from, system_clock::time_point to) {
  return std::chrono::duration<double, std::milli>(to - from).count();
}

// Polls the map every 2 ms until `done` holds for a snapshot, at most `limit`; when it held.
std::optional<system_clock::time_point> poll_until(PlcReader& plc, const std::function<bool(const Snapshot&)>& done,
                                                   milliseconds limit) {
  const auto until = system_clock::now() + limit;
  while (system_clock::now() < until) {
    if (const auto r = plc.read(); r && done(*r)) return system_clock::now();
    std::this_thread::sleep_for(milliseconds(2));
  }
  return std::nullopt;
}

bool camera_fault_and_safe(const Snapshot& r) {
  return fault_active(r, FaultCode::camera) && has_status(r, StatusBit::safe_state) &&
         r[reg::fault_code] == static_cast<std::uint16_t>(FaultCode::camera);
}
bool normal(const Snapshot& r) { return r[reg::fault_code] == 0 && !has_status(r, StatusBit::safe_state); }

// When the cell's log (spdlog's "[YYYY-mm-dd HH:MM:SS.mmm]", local time) says `what` for the n-th
// time (1-based).
std::optional<system_clock::time_point> logged_at(const std::string& log_file, const std::string& what, int nth) {
  std::ifstream in(log_file);
  int seen = 0;
  for (std::string line; std::getline(in, line);) {
    if (line.find(what) == std::string::npos || ++seen < nth || line.size() < 25 || line[0] != '[') continue;
    std::tm tm{};
    if (::strptime(line.c_str() + 1, "%Y-%m-%d %H:%M:%S", &tm) == nullptr) return std::nullopt;
    tm.tm_isdst = -1;
    const int ms = std::atoi(line.c_str() + 21);
    return system_clock::from_time_t(std::mktime(&tm)) + milliseconds(ms);
  }
  return std::nullopt;
}

}  // namespace

TEST_CASE("cell_run_goes_to_its_safe_state_when_its_gige_camera_dies_and_comes_back_without_a_restart") {
  SKIP_WITHOUT_PRIVATE_NETWORK();
  const std::string fake_program = find_in_path("arv-fake-gv-camera-0.8");
  REQUIRE_MESSAGE(!fake_program.empty(), "arv-fake-gv-camera-0.8 not found on PATH: install Debian's aravis-tools");
  const std::filesystem::path dir = temp_dir();
  const int port = free_port();
  std::ofstream(dir / "line.yaml") << line_file(port);
  const std::string log = (dir / "cell.log").string();
  Child cell({CELL_BINARY_DIR "/cell/app/cell", "run", "--line", (dir / "line.yaml").string(), "--json"},
             (dir / "run.json").string(), log);
  PlcReader plc(port);

  // No camera yet: the cell runs in its safe state, saying why.
  const auto up = poll_until(plc, camera_fault_and_safe, milliseconds(20000));
  REQUIRE_MESSAGE(up.has_value(), "the cell did not show the missing camera; its log: " << dir / "cell.log");
  Child fake({fake_program, "-i", "127.0.0.1", "-s", kSerial});
  REQUIRE_MESSAGE(poll_until(plc, normal, milliseconds(30000)).has_value(), "frames never flowed; log: " << log);
  std::uint32_t count = fault_count(*plc.read(), FaultCode::camera);
  CHECK(count >= 1);

  const double period_ms = 1000.0 / kFrameRateHz;
  for (int round = 1; round <= 2; ++round) {
    CAPTURE(round);
    std::this_thread::sleep_for(milliseconds(1500));
    const Snapshot before = *plc.read();
    REQUIRE_MESSAGE(normal(before), "not normal before the kill: fault code " << before[reg::fault_code]
                                        << ", safe state " << has_status(before, StatusBit::safe_state)
                                        << "; log: " << log);
    fake.kill(SIGKILL);
    const auto killed = system_clock::now();
    const auto safe = poll_until(plc, camera_fault_and_safe, milliseconds(5000));
    REQUIRE(safe.has_value());
    // One more episode (and the incomplete frames the kill cut short: code 4 counts those too).
    const std::uint32_t during = fault_count(*plc.read(), FaultCode::camera);
    CHECK(during > count);
    count = during;
    std::this_thread::sleep_for(milliseconds(1000));
    CHECK(camera_fault_and_safe(*plc.read()));  // still safe while the camera is gone
    fake.start();
    const auto restarted = system_clock::now();
    const auto back = poll_until(plc, normal, milliseconds(30000));
    REQUIRE_MESSAGE(back.has_value(), "the cell did not come back; log: " << log);
    CHECK(cell.running());
    const auto flowing = logged_at(log, "frames flow again (frame", round + 1);
    REQUIRE(flowing.has_value());
    MESSAGE(fmt::format("round {}: camera killed -> safe state and fault code 4 on the PLC map: {:.0f} ms ({:.1f} frame "
                        "periods of {:.0f} ms); camera restarted -> frames flow again: {:.0f} ms; -> normal operation "
                        "(code 4 cleared after the hold of a view's length of belt, {:.0f} mm at {:.0f} mm/s): {:.0f} ms",
                        round, ms_since(killed, *safe), ms_since(killed, *safe) / period_ms, period_ms,
                        ms_since(restarted, *flowing), 2 * 320 / 3.0, kBeltMmS, ms_since(restarted, *back)));
    count = fault_count(*plc.read(), FaultCode::camera);
  }

  // Stopped by a signal, the run ends cleanly with its table.
  const int status = cell.kill(SIGINT);
  CHECK(WIFEXITED(status));
  std::ifstream json_in(dir / "run.json");
  const nlohmann::json run = nlohmann::json::parse(json_in, nullptr, false);
  REQUIRE_FALSE(run.is_discarded());
  CHECK(run["stopped"] == true);
  CHECK(run["total"]["camera_faults"].get<std::uint64_t>() == 3);  // missing at the start, two kills
  CHECK(run["total"]["frames"].get<std::uint64_t>() > 0);
  CHECK(run["total"]["camera_faults"].get<std::uint64_t>() + run["total"]["frames_corrupt"].get<std::uint64_t>() == count);
  std::filesystem::remove_all(dir);
}
