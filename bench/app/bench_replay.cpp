// Replay throughput: frames per second through the whole cell (decode, detect, track, inspect,
// decide) from a lossless recording (FFV1 and raw), on one core, at 640x480 and 1280x1024, with the shipped
// recipes; and a frame's processing alone (the loop's own wall time, without the decode). The
// baseline in the same run is the decode alone: the same recording read through the file camera.
//
//   bench_replay [--parts N] [--out FILE]   (run from the repository: it reads recipes/products)
#include <sched.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>

#include <nlohmann/json.hpp>

#include "cell/app/composition.hpp"
#include "cell/app/sim_run.hpp"
#include "cell/camera/make_camera.hpp"

namespace fs = std::filesystem;
using namespace cell;

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// The file camera alone, as fast as it decodes: the part of a replay that is not the cell.
double decode_fps(const fs::path& recording, std::size_t& frames) {
  camera::CameraConfig cc;
  cc.kind = camera::CameraKind::file;
  cc.file.path = recording.string();
  plc_io::VirtualClock clock;
  auto cam = camera::make_camera(cc, clock);
  if (!cam->open().ok()) throw std::runtime_error("cannot open " + recording.string());
  camera::Frame f;
  frames = 0;
  const auto t0 = std::chrono::steady_clock::now();
  while (cam->grab(f, plc_io::ns_from_ms(1000)).ok()) ++frames;
  return static_cast<double>(frames) / seconds_since(t0);
}

nlohmann::json one_case(const std::string& product, int width, int height, int parts, camera::RecordingFormat format,
                        const fs::path& dir) {
  app::SimRunOptions o;
  o.product = product;
  o.parts = parts;
  o.width = width;
  o.height = height;
  o.speed_mm_s = 400;
  app::LineConfig live = app::to_line_config(o);
  app::RunHooks record;
  const std::string format_name = format == camera::RecordingFormat::raw ? "raw" : "ffv1";
  const fs::path rec = dir / (product + "-" + std::to_string(width) + "-" + format_name);
  record.record_dir = rec;
  record.record_format = format;
  app::run_line(live, record);

  app::LineConfig replay = live;
  replay.camera_config.kind = camera::CameraKind::file;
  replay.camera_config.file.path = rec.string();
  replay.active_recipe = product == "can" ? o.can_recipe : o.gear_recipe;
  replay.field_io.reject = app::RejectOutputKind::none;
  replay.field_io.confirm = app::ConfirmInputKind::none;
  replay.field_io.encoder = app::EncoderKind::recorded;
  const auto t0 = std::chrono::steady_clock::now();
  const app::RunResult r = app::run_line(replay, {});
  const double wall = seconds_since(t0);
  const line::RunTable& t = r.tables.at(0);
  std::size_t decoded = 0;
  const double decode = decode_fps(rec, decoded);
  const auto& p = t.timing.processing;
  double sum = 0;
  for (float v : p.samples_ms) sum += v;
  return {{"product", product},
          {"recording", format_name},
          {"width", width},
          {"height", height},
          {"frames", t.counters.frames},
          {"parts", t.counters.parts},
          {"cell_frames_per_s", static_cast<double>(t.counters.frames) / wall},
          {"processing_ms", {{"mean", p.count() ? sum / static_cast<double>(p.count()) : 0.0},
                             {"p50", p.percentile(50)},
                             {"p99", p.percentile(99)},
                             {"max", p.max()}}},
          {"baseline_decode_only_frames_per_s", decode},
          {"wall_s", wall}};
}

}  // namespace

int main(int argc, char** argv) {
  int parts = 40;
  std::string out = "bench/results/bench_replay.json";
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--parts") parts = std::atoi(argv[i + 1]);
    if (a == "--out") out = argv[i + 1];
  }
  // One core: the replay (decode and cell) on CPU 0, as a line's dedicated core would run it.
  cpu_set_t one;
  CPU_ZERO(&one);
  CPU_SET(0, &one);
  sched_setaffinity(0, sizeof(one), &one);
  char tmpl[] = "/tmp/cell-bench-replay-XXXXXX";
  const fs::path dir = mkdtemp(tmpl);
  nlohmann::json j;
  j["what"] = "replay of a lossless recording (FFV1 video, or raw frames) through the whole cell on one core; "
              "400 mm/s simulated line; baseline: the same recording decoded alone";
  j["parts_per_case"] = parts;
  for (const auto& [w, h] : {std::pair{640, 480}, std::pair{1280, 1024}})
    for (const char* product : {"gear", "can"})
      for (const auto format : {camera::RecordingFormat::ffv1, camera::RecordingFormat::raw})
        j["cases"].push_back(one_case(product, w, h, parts, format, dir));
  fs::remove_all(dir);
  std::cout << j.dump(2) << '\n';
  if (!out.empty()) std::ofstream(out) << j.dump(2) << '\n';
  return 0;
}
