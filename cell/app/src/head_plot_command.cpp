// `cell head-plot DIR`: the tracking error of a recorded follow (`cell run --record DIR` with a
// head: DIR/head_trace.csv) drawn over time as a PNG, with the tolerance area's bounds.
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>

#include "cell/app/commands.hpp"
#include "cell/app/head_recording.hpp"

namespace cell::app {

void add_head_plot_command(CLI::App& cli) {
  struct Options {
    std::filesystem::path trace, out;
  };
  auto o = std::make_shared<Options>();
  auto* cmd = cli.add_subcommand("head-plot", "Draw a recorded follow's tracking error over time as a PNG (docs/pan-tilt.md).");
  cmd->add_option("trace", o->trace, "the recording folder of `cell run --record` with a head, or its head_trace.csv")->required();
  cmd->add_option("-o,--out", o->out, "the PNG to write (default: head_error.png beside the trace)");
  cmd->callback([o] {
    const std::filesystem::path csv = std::filesystem::is_directory(o->trace) ? o->trace / kHeadTraceFile : o->trace;
    const std::filesystem::path png = o->out.empty() ? csv.parent_path() / kHeadErrorPicture : o->out;
    plot_head_trace(csv, png);
    std::cout << png.string() << "\n";
  });
}

}  // namespace cell::app
