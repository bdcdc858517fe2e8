#pragma once
// The recording of a follow (`cell run --record DIR` with a pan/tilt head), beside the frames the
// inspection camera's recorder writes:
//
//   DIR/head_trace.csv   one row per update of the aim controller (every frame): time, frame,
//                        belt travel, the pose read back, the head's state, the followed part's
//                        sequence, its error from the image centre (px), whether it is inside the
//                        tolerance area, the follow time the update added to the run's table, and
//                        the tolerance area's half width and half height (px);
//   DIR/head/            the head camera's view of every frame, recorded as FrameRecorder writes
//                        frames (frames.mkv or png/, frames.jsonl): on the simulated line, rendered
//                        from the head's pose at the exposure (virtual time only: under the wall
//                        clock the simulator's renderer belongs to the camera's threads);
//   DIR/head_error.png   the error over time with the tolerance area's bounds (`cell head-plot`).
//
// The rows add up to the run's head table: the error's RMS and max over the rows with an error,
// the share inside the tolerance area = sum(follow_dt_s of rows inside) / sum(follow_dt_s).
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "cell/camera/frame_recorder.hpp"
#include "cell/line/head_follow.hpp"
#include "cell/sim/line.hpp"
#include "cell/sim/sim_head.hpp"

namespace cell::app {

inline constexpr const char* kHeadTraceFile = "head_trace.csv";
inline constexpr const char* kHeadFramesFolder = "head";
inline constexpr const char* kHeadErrorPicture = "head_error.png";

struct HeadTraceRow {
  double time_s = 0.0;
  std::uint64_t frame = 0;
  double travel_mm = 0.0;
  double pan_deg = 0.0, tilt_deg = 0.0;
  std::string state;
  std::optional<std::uint64_t> seq;
  std::optional<double> error_x_px, error_y_px;
  bool inside = false;
  double follow_dt_s = 0.0;
  double tolerance_x_px = 0.0, tolerance_y_px = 0.0;  // half the tolerance area's width, height
};

// The figures of the run's head table, from the rows alone.
struct HeadTraceFigures {
  double error_rms_px = 0.0, error_max_px = 0.0;
  double follow_s = 0.0, inside_s = 0.0;
  std::uint64_t error_frames = 0;
  double inside_share() const { return follow_s > 0 ? inside_s / follow_s : 0.0; }
};
HeadTraceFigures figures_of(const std::vector<HeadTraceRow>& rows);

class HeadRecording {
 public:
  // `line` and `head`: the simulated line and its head, whose camera view is rendered and recorded
  // (both null: the trace only). Throws std::runtime_error naming the file it cannot write.
  HeadRecording(const std::filesystem::path& folder, const tracking::AimConfig& aim, sim::Line* line,
                sim::SimPanTiltHead* head, double rate_hz, camera::RecordingFormat format);
  ~HeadRecording();
  HeadRecording(const HeadRecording&) = delete;
  HeadRecording& operator=(const HeadRecording&) = delete;

  void on_sample(const line::HeadSample& s);
  // Flushes the trace, closes the head frames' recording and draws head_error.png. Idempotent.
  void close();

 private:
  std::filesystem::path folder_;
  std::string title_;
  double tolerance_x_px_, tolerance_y_px_;
  sim::Line* line_;
  sim::SimPanTiltHead* head_;
  std::ofstream csv_;
  std::unique_ptr<camera::FrameRecorder> frames_;
  cv::Mat view_;
  bool closed_ = false;
};

// Reads a head_trace.csv; a bad line is an error naming the file and the line.
std::vector<HeadTraceRow> read_head_trace(const std::filesystem::path& csv);
// The error's x and y over time, one panel each, the tolerance area's bounds drawn, follows apart.
cv::Mat draw_head_error(const std::vector<HeadTraceRow>& rows, const std::string& title);
// read_head_trace + draw_head_error + the PNG written (the error names the file).
void plot_head_trace(const std::filesystem::path& csv, const std::filesystem::path& png, std::string title = {});

}  // namespace cell::app
