// SIGTERM and SIGINT end `cell run` cleanly: every part still tracked is judged, every reject owed
// fires, the reject output is left at its safe (de-energised) level, every verdict is in the event
// store, and the table is printed. The cell is the real binary, its reject output a coil wired to
// energise to pass on a libmodbus peer (loopback), so the coil's last write is what a dead cell
// leaves on the line.
#include <doctest/doctest.h>
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "../plc_io/modbus_peer.hpp"
#include "cell/services/event_store.hpp"

extern char** environ;

namespace fs = std::filesystem;

namespace {

struct Spawned {
  pid_t pid = -1;
  int out_fd = -1;  // the child's stdout
};

Spawned spawn_cell(const std::vector<std::string>& args) {
  int pipe_fds[2];
  REQUIRE(pipe(pipe_fds) == 0);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_adddup2(&fa, pipe_fds[1], STDOUT_FILENO);
  posix_spawn_file_actions_addclose(&fa, pipe_fds[0]);
  posix_spawn_file_actions_addopen(&fa, STDERR_FILENO, "/dev/null", O_WRONLY, 0);
  std::vector<char*> argv;
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  Spawned s;
  REQUIRE(posix_spawn(&s.pid, argv[0], &fa, nullptr, argv.data(), environ) == 0);
  posix_spawn_file_actions_destroy(&fa);
  close(pipe_fds[1]);
  s.out_fd = pipe_fds[0];
  return s;
}

std::string read_all(int fd) {
  std::string out;
  char buf[4096];
  for (ssize_t n; (n = read(fd, buf, sizeof buf)) > 0;) out.append(buf, static_cast<std::size_t>(n));
  close(fd);
  return out;
}

void stop_and_check(int signal_number) {
  INFO("signal ", signal_number);
  plc_io::SteadyClock clock;
  test_modbus::ModbusPeer peer(clock);
  const fs::path dir = fs::temp_directory_path() / ("cell-stop-test-" + std::to_string(getpid()) + "-" + std::to_string(signal_number));
  fs::create_directories(dir);
  const fs::path io = dir / "io.yaml", db = dir / "records.db";
  std::ofstream(io) << "reject_output:\n  kind: modbus_coil\n  energise_to: pass\n  host: 127.0.0.1\n  port: "
                    << peer.port() << "\n  unit: 1\n  address: 3\n  response_timeout_ms: 500\n"
                    << "confirm_input:\n  kind: none\n";
  // Far more parts than it will see: the signal, not the belt, ends the run.
  Spawned cell = spawn_cell({CELL_BINARY_DIR "/cell/app/cell", "run", "--product", "gear", "--parts", "500", "--speed",
                             "400", "--real-time", "--io", io.string(), "--db", db.string(), "--json", "--recipes",
                             CELL_SOURCE_DIR "/recipes/products"});
  // Running: the gate held open, and at least one reject pulsed (the coil dropped and raised again).
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (peer.writes().size() < 3 && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  REQUIRE(peer.writes().size() >= 3);
  CHECK(peer.writes().front().on);
  REQUIRE(kill(cell.pid, signal_number) == 0);
  const std::string out = read_all(cell.out_fd);
  int status = 0;
  REQUIRE(waitpid(cell.pid, &status, 0) == cell.pid);
  REQUIRE(WIFEXITED(status));  // it exited, it was not killed by the signal
  CHECK((WEXITSTATUS(status) == 0 || WEXITSTATUS(status) == 3));
  const auto j = nlohmann::json::parse(out);
  CHECK(j["stopped"] == true);
  const auto& total = j["total"];
  const std::uint64_t parts = total["parts_seen"];
  CHECK(parts > 0);
  CHECK(parts < 500);
  CHECK(total["rejects_fired"] == total["rejected"]);  // every reject owed went out before it stopped
  const auto writes = peer.writes();
  CHECK_FALSE(writes.back().on);  // left de-energised: the gate closed
  CHECK(writes.size() == 2 * static_cast<std::size_t>(total["rejects_fired"]) + 2);
  const cell::services::EventStore store(db);
  const auto lifetime = store.counters("lifetime");
  REQUIRE(lifetime.size() == 1);
  CHECK(lifetime[0].values.at("total") == parts);  // every verdict recorded
  fs::remove_all(dir);
}

}  // namespace

TEST_CASE("SIGTERM ends a run cleanly: rejects owed fired, output de-energised, every verdict recorded") {
  stop_and_check(SIGTERM);
}

TEST_CASE("SIGINT does the same") { stop_and_check(SIGINT); }
