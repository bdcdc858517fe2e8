#pragma once
// The composition root: the one place that builds every device and service a line file names (the
// camera, the belt encoder, the reject output and its confirmation input, the PLC server, the
// control channel, the event store) and runs the line's loop on them. The simulator's devices are
// kind `sim` of each, built here like any other; nothing below this includes cell/sim.
#include <atomic>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "cell/app/line_file.hpp"
#include "cell/camera/frame_recorder.hpp"
#include "cell/line/cell_loop.hpp"
#include "cell/line/report.hpp"
#include "cell/line/truth.hpp"
#include "cell/services/event_store.hpp"
#include "cell/sim/line.hpp"
#include "cell/sim/twins.hpp"

namespace cell::app {

// What a run adds to its line file: for tests and the command line, never for a plant's config.
struct RunHooks {
  sim::SimFaults faults;                        // injected into the simulator's twins
  std::vector<sim::SpeedChange> speed_changes;  // the simulated belt's speed profile after the start
  std::function<void(line::CellLoop&)> each_cycle;  // called after every cycle (tests observe the loop)
  // Wraps the camera the line file names (tests change what it sees, e.g. a band across every frame);
  // `line` is the simulated line of the batch, or null.
  std::function<std::unique_ptr<camera::Camera>(std::unique_ptr<camera::Camera>, sim::Line* line)> wrap_camera;
  // The simulated line's world (its belt, arm, confirmation sensor and truth) behind the line file's
  // camera of another kind: a test that serves the simulator's frames over GigE Vision through a
  // fake camera (the line file refuses a sim device beside another camera). `line` in wrap_camera is
  // then that batch's line, and the camera must end the run (end_of_stream) when the line does.
  bool simulated_world = false;
  // Called when a batch's clock starts (the line's time 0), before the loop takes its first frame.
  std::function<void(const plc_io::Clock&)> clock_started;
  std::optional<line::Truth> truth;             // challenge parts to score the run against (--truth)
  std::filesystem::path write_truth;            // sim: write the truth of what it drew (docs/truth.md)
  std::filesystem::path record_dir;             // record every frame delivered, with its belt travel
  camera::RecordingFormat record_format = camera::RecordingFormat::ffv1;
  // Each verdict as it is published (to the PLC map and here), after its record has committed
  // (at once when there are no records: then `record.seq` is 0). On the records' writer thread.
  std::function<void(const services::PartRecord& record)> on_published;
  bool show_progress = false;
  const std::atomic<bool>* stop = nullptr;      // set (SIGINT/SIGTERM): the run ends cleanly
};

struct RunResult {
  std::vector<line::RunTable> tables;            // one per batch (a product of the simulated line)
  std::vector<line::JoinedVerdict> verdicts;     // every verdict, with its known part when scored
  bool scored = false;                           // against a truth (the simulator's or --truth)
  bool stopped = false;                          // ended by the stop flag, not by its source
  double elapsed_s = 0.0;                        // wall time
};

// Builds the cell the configuration describes and runs it until its source ends (the simulated
// line's last part past the arm, the footage's last frame) or the stop flag is set. Throws
// std::runtime_error naming the device or file when something cannot start.
RunResult run_line(const LineConfig& config, const RunHooks& hooks = {});

// The lowest frame rate (Hz) at which every part is seen wholly in view past the inspection trigger
// at least once at the simulated belt's speed: below it, parts leave uninspected and some are seen
// too few times to be judged at all. 0 when the camera is not the simulator's.
double min_whole_view_frame_rate_hz(const LineConfig& config);

// The configuration as the cell will run it: derived values (the optical axis, the inspection zone,
// the simulated camera's frame rate) filled in, for `cell line check`.
LineConfig resolved(const LineConfig& config);

// Whether this process may run on `cpu` (its affinity mask holds it): what loop.cpu accepts.
bool may_run_on_cpu(int cpu);

}  // namespace cell::app
