#pragma once
// Each `cell` subcommand registers itself on the top-level CLI11 app.
namespace CLI {
class App;
}

namespace cell::app {

void add_run_command(CLI::App& cli);
void add_line_command(CLI::App& cli);  // `line check`, `line schema`
void add_inspect_command(CLI::App& cli);
void add_history_command(CLI::App& cli);  // also `counters`
void add_events_command(CLI::App& cli);
void add_show_command(CLI::App& cli);
void add_recipe_command(CLI::App& cli);
void add_calibrate_command(CLI::App& cli);
void add_teach_command(CLI::App& cli);
void add_cameras_command(CLI::App& cli);
void add_hmi_command(CLI::App& cli);     // `hmi hash-token`
void add_report_command(CLI::App& cli);
void add_head_plot_command(CLI::App& cli);  // `head-plot`: a recorded follow's error as a PNG  // `report`: a run or a shift as one HTML page

}  // namespace cell::app
