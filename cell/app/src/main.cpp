// cell: the controller of a conveyor sorting cell. Subcommands live one per file in this folder.
#include <CLI/CLI.hpp>

#include "cell/app/commands.hpp"

int main(int argc, char** argv) {
  CLI::App cli{"cell: controller of a conveyor inspection and sorting cell"};
  cli.require_subcommand(1);
  cell::app::add_run_command(cli);
  cell::app::add_recipe_command(cli);
  cell::app::add_calibrate_command(cli);
  CLI11_PARSE(cli, argc, argv);
  return 0;
}
