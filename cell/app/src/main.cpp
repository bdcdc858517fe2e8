// cell: the controller of a conveyor sorting cell. Subcommands live one per file in this folder.
#include <cstdio>
#include <exception>

#include <CLI/CLI.hpp>

#include "cell/app/commands.hpp"

int main(int argc, char** argv) {
  CLI::App cli{"cell: controller of a conveyor inspection and sorting cell.\n"
               "`cell run` with no options runs the simulated line on the shipped products."};
  cli.require_subcommand(1);
  cli.footer("Run `cell SUBCOMMAND --help` for each subcommand's options.");
  cell::app::add_run_command(cli);
  cell::app::add_line_command(cli);
  cell::app::add_inspect_command(cli);
  cell::app::add_history_command(cli);
  cell::app::add_recipe_command(cli);
  cell::app::add_calibrate_command(cli);
  cell::app::add_teach_command(cli);
  cell::app::add_cameras_command(cli);
  try {
    cli.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return cli.exit(e);
  } catch (const std::exception& e) {
    // Start-up and configuration errors: one clear sentence, naming the file or key.
    std::fprintf(stderr, "cell: error: %s\n", e.what());
    return 2;
  }
  return 0;
}
