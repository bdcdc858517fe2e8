#pragma once
// The simulated line: a belt carrying parts (cans or gears, some defective) under a camera, and a
// reject arm downstream. It knows the truth of every part, so a run can be scored against it.
// The line is the world; the devices that look at it (SimCamera, SimBelt, SimRejectArm in
// twins.hpp) are the same interfaces a real line's devices implement.
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "cell/sim/render.hpp"
#include "plc_io/clock.hpp"
#include "plc_io/reject_defaults.hpp"

namespace cell::sim {

// The belt runs at belt_speed_mm_s from the start, then at each change's speed from its time on
// (a stop is speed 0): the world's belt, which the encoder twin reads and the camera sees.
struct SpeedChange {
  double at_s = 0.0;
  double speed_mm_s = 0.0;
};

struct LineConfig {
  Product product = Product::gear;
  int parts = 100;
  double defect_rate = 0.25;       // fraction of parts made defective (defect kind drawn uniformly)
  double belt_speed_mm_s = 40.0;
  std::vector<SpeedChange> speed_changes;  // in time order; empty = constant speed
  int width_px = 640;
  int height_px = 480;
  double px_per_mm = 3.0;
  double frame_rate_hz = 0.0;      // 0 = auto: see auto_frame_rate_hz()
  double exposure_scale = 0.75;    // the camera is set up with headroom: nominal brightness x this
  double gain_drift = 0.30;        // lighting gain varies by +- this fraction
  double gain_period_s = 17.0;
  double noise_sigma = 2.0;        // sensor noise, gray levels
  double exposure_us = 100.0;      // motion blur = speed x exposure (only with motion_blur)
  bool motion_blur = false;
  double gap_min_mm = 15.0;        // free belt between consecutive parts
  double gap_max_mm = 60.0;
  double arm_x_mm = plc_io::reject_defaults::arm_x_mm;        // reject arm position from the optical axis
  double arm_latency_ms = plc_io::reject_defaults::latency_ms;  // the simulated arm's true command-to-strike latency
  std::uint64_t seed = 1;
};

// Frame rate that gives every part at least four whole views at the belt's speed (never below
// 10 Hz): the free travel while wholly in view, divided by the travel per frame.
double auto_frame_rate_hz(const LineConfig& c);
double field_of_view_x_mm(const LineConfig& c);

struct TruthPart {
  std::uint64_t index = 0;  // 0-based order of arrival
  PartLook look;
  double u_mm = 0.0;        // belt-fixed coordinate of the centre (x at zero travel)
  double y_mm = 0.0;        // across the belt, from the optical axis
  double length_mm = 0.0;   // along the belt
  bool defective() const { return look.defect != Defect::none; }
  double leading_edge_u_mm() const { return u_mm + length_mm / 2.0; }
};

// A stretch of the view along the belt, x from the optical axis, downstream positive.
struct ViewBandMm {
  double from_x_mm = 0.0;
  double to_x_mm = 0.0;
  bool reaches(double centre_x_mm, double length_mm) const {
    return centre_x_mm + length_mm / 2.0 >= from_x_mm && centre_x_mm - length_mm / 2.0 <= to_x_mm;
  }
};

// What the simulated arm did when it was commanded.
struct ArmStrike {
  plc_io::TimeNs command_time = 0;
  plc_io::TimeNs strike_time = 0;
  std::optional<std::uint64_t> part_index;  // the part in front of the arm at the strike, if any
  double position_error_mm = 0.0;  // that part's leading edge minus the arm position, at the strike
};

class Line {
 public:
  explicit Line(LineConfig config);

  const LineConfig& config() const { return config_; }
  double frame_rate_hz() const { return frame_rate_hz_; }
  double travel_mm(plc_io::TimeNs t) const;
  double speed_mm_s(plc_io::TimeNs t) const;
  // The first time the belt has travelled `travel_mm` (the inverse of travel_mm()); 0 if never.
  plc_io::TimeNs time_at_travel(double travel_mm) const;
  // Time at which the last part has passed the arm: the run is over.
  plc_io::TimeNs end_time() const;

  // Renders what the camera sees at time t into `frame` (CV_8UC1, width x height). The parts'
  // sprites are made on first need, or beforehand by prepare_sprites(); either way the same pixels.
  // With `hidden`, the parts that reach into that band of the view are left out (SimFaults' blind band).
  void render(plc_io::TimeNs t, cv::Mat& frame, std::optional<ViewBandMm> hidden = std::nullopt);
  // Makes the sprite of every part that is in view at some time in [from, until] and has none yet
  // (a can's costs tens of ms: on the wall clock a helper thread does this ahead of the camera, so a
  // frame costs only its composition). Thread-safe against render() and strike(). Returns how many
  // it made.
  std::size_t prepare_sprites(plc_io::TimeNs from, plc_io::TimeNs until);
  // The same for a camera that is not the fixed one (the camera on the pan/tilt head), given by
  // its homography belt mm (x, y) -> image px: belt and parts are composed on a belt-plane canvas
  // at px_per_mm, warped into the frame, then the sensor noise is added (render_view.cpp). Its
  // belt texture is wider than render()'s (the head sees past the fixed view's edges), so the
  // grain differs from render()'s.
  void render_view(plc_io::TimeNs t, const cv::Matx33d& image_from_belt_mm, cv::Mat& frame);

  // The arm struck (its command at `command_time`). Thread-safe against render() and strike_at():
  // in real time the actuation thread strikes while the processing thread renders.
  void strike(plc_io::TimeNs command_time);
  std::size_t strike_count() const;
  std::optional<ArmStrike> strike_at(std::size_t index) const;

  const std::vector<TruthPart>& truth() const { return parts_; }
  const std::vector<ArmStrike>& strikes() const { return strikes_; }  // after the run

 private:
  void lay_out_parts();
  // The sprite of part `index`, made (outside any lock) if it has none; its leading offset is kept.
  std::shared_ptr<const Sprite> sprite_of(std::size_t index);
  double gain_at(plc_io::TimeNs t) const;
  double leading_offset_mm(std::size_t index);
  bool gone_downstream(const TruthPart& p, double travel_mm) const;
  bool still_upstream(const TruthPart& p, double travel_mm) const;

  LineConfig config_;
  double frame_rate_hz_;
  BeltTexture belt_;
  std::vector<TruthPart> parts_;
  // Sprites are made once, when a part first comes into view (or ahead of it), and freed when it has
  // passed; where each part's leading edge sits is read off its sprite then and kept, so the arm
  // never waits for a sprite. The lock is held only to look up or store, never while rendering.
  mutable std::mutex sprites_mutex_;
  std::vector<std::shared_ptr<const Sprite>> sprites_;
  std::vector<std::optional<double>> leading_offsets_mm_;
  std::size_t first_unprepared_ = 0;  // prepare_sprites(): parts before this one have been made
  mutable std::mutex strikes_mutex_;  // strikes_: the arm appends, the confirmation sensor reads
  std::vector<ArmStrike> strikes_;
  std::uint64_t frames_rendered_ = 0;  // the camera's thread only
  std::unique_ptr<BeltTexture> wide_belt_;  // render_view()'s, made on first use (camera's thread)
};

}  // namespace cell::sim
