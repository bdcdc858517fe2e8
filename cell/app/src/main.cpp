// cell: the controller of a conveyor sorting cell. Subcommands live one per file in this folder.
#include <cstdio>
#include <exception>
#include <string>

#include <CLI/CLI.hpp>

#include "cell/app/commands.hpp"
#include "plc_io/log.hpp"
#include "safe_input/image.hpp"

int main(int argc, char** argv) {
  // OpenCV's own decoder pixel limit, read once when OpenCV loads: set for this process by
  // re-executing with OPENCV_IO_MAX_IMAGE_PIXELS (our header check guards every read regardless).
  if (const std::string why = safe_input::apply_opencv_pixel_limit(argv); !why.empty())
    plc_io::logger("app")->warn("OpenCV pixel limit not set ({}); image headers are still checked first", why);
  CLI::App cli{"cell: controller of a conveyor inspection and sorting cell.\n"
               "`cell run` with no options runs the simulated line on the shipped products."};
  cli.require_subcommand(1);
  cli.footer("Run `cell SUBCOMMAND --help` for each subcommand's options.");
  cell::app::add_run_command(cli);
  cell::app::add_line_command(cli);
  cell::app::add_inspect_command(cli);
  cell::app::add_history_command(cli);
  cell::app::add_events_command(cli);
  cell::app::add_show_command(cli);
  cell::app::add_recipe_command(cli);
  cell::app::add_calibrate_command(cli);
  cell::app::add_teach_command(cli);
  cell::app::add_cameras_command(cli);
  cell::app::add_hmi_command(cli);
  cell::app::add_report_command(cli);
  cell::app::add_head_plot_command(cli);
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
