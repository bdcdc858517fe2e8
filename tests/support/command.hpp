#pragma once
// Runs a command line through the shell, as a user at a terminal would, and keeps what it said
// (standard output and error together) and its exit status. For tests that drive the `cell`
// executable or an independent tool (pymodbus, mbpoll) as separate processes.
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

#include <doctest/doctest.h>

namespace cell_tests {

struct CommandRun {
  int status = -1;  // the exit status; -1 when the command did not exit by itself (a signal)
  std::string out;  // standard output and standard error, interleaved as written
};

inline CommandRun run_command(const std::string& command) {
  FILE* pipe = ::popen((command + " 2>&1").c_str(), "r");
  REQUIRE_MESSAGE(pipe != nullptr, "could not start: " << command);
  CommandRun run;
  std::array<char, 4096> buf{};
  std::size_t n = 0;
  while ((n = std::fread(buf.data(), 1, buf.size(), pipe)) > 0) run.out.append(buf.data(), n);
  const int status = ::pclose(pipe);
  run.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return run;
}

#ifdef CELL_EXE
// The `cell` executable under test (CELL_EXE, set by the test's CMakeLists), with `args`.
inline CommandRun run_cell(const std::string& args) { return run_command(std::string(CELL_EXE) + " " + args); }
#endif

}  // namespace cell_tests
