#include <CLI/CLI.hpp>

#include "cell/app/commands.hpp"

namespace cell::app {

void add_run_command(CLI::App& cli) {
  auto* run = cli.add_subcommand("run", "run the cell (default: the simulated line)");
  run->callback([] {});
}

}  // namespace cell::app
