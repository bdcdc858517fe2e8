#pragma once
// The calibration file: one YAML file with every calibrated value, the date and method of each
// part, and its residuals. Each `cell calibrate` step rewrites its own section and keeps the
// others. A part whose residuals exceed the stated limit is refused at load.
#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "calibration/belt_frame.hpp"
#include "calibration/head_geometry.hpp"
#include "safe_input/expected.hpp"
#include "safe_input/input_error.hpp"

namespace calibration {

// Stated limits (docs/calibration.md). A calibration above them is refused, not used.
inline constexpr double kMaxReprojectionRmsPx = 0.5;   // intrinsics, over all images
inline constexpr double kMaxScaleResidualPx = 0.5;     // belt frame fit, rms
inline constexpr double kMaxBeltSpeedResidualMm = 1.0; // belt speed / encoder fit, rms
inline constexpr double kMaxRejectJitterMs = 5.0;      // std of the measured latency
inline constexpr double kMaxHeadResidualPx = 1.0;      // pan/tilt head fit over all views, rms
inline constexpr std::uintmax_t kMaxCalibrationFileBytes = 256 * 1024;

struct ImageResidual {
  std::string image;   // file name
  double rms_px = 0.0;
};

struct Intrinsics {
  bool present = false;
  std::string method = "chessboard";
  std::string date;              // ISO 8601 UTC
  int image_width = 0;
  int image_height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  std::array<double, 5> dist{};  // k1 k2 p1 p2 k3 (OpenCV order)
  double rms_px = 0.0;           // reprojection error over all corners
  std::vector<ImageResidual> per_image;
  std::vector<std::string> refused_images;  // board not found
  int board_cols = 0, board_rows = 0;       // inner corners
  double square_mm = 0.0;
};

struct BeltFrameCal {
  bool present = false;
  std::string method = "chessboard";  // chessboard | reference_part | entered
  std::string date;
  BeltFrame frame;
  double residual_px = 0.0;  // rms of the fit
};

struct BeltMotion {
  bool present = false;
  std::string method = "tracked_part";  // tracked_part | entered
  std::string date;
  double speed_mm_per_s = 0.0;
  double mm_per_count = 0.0;  // 0 = no encoder
  double residual_mm = 0.0;   // rms of the position fit
  int samples = 0;
};

struct RejectArm {
  bool present = false;
  std::string method = "test_fires";  // test_fires | entered
  std::string date;
  double latency_ms = 0.0;   // command to arm hitting the part
  double jitter_ms = 0.0;    // std of the latency over the fires
  double arm_x_mm = 0.0;     // belt x of the arm, from the camera's optical axis
  int fires = 0;
  int missed = 0;            // fires without a confirmation
};

struct Calibration {
  int schema_version = 1;
  std::string date;  // of the last change
  Intrinsics intrinsics;
  BeltFrameCal belt_frame;
  BeltMotion belt;
  RejectArm reject;
  HeadGeometry head;  // the pan/tilt head (head_geometry.hpp); absent for a fixed camera
};

using CalibrationError = safe_input::InputError;

using CalibrationResult = safe_input::Expected<Calibration, CalibrationError>;

// Loads and validates: types, ranges, and the residual limits above.
CalibrationResult load_calibration(const std::filesystem::path& file);

// The YAML text of a calibration (what save_calibration writes).
std::string to_yaml(const Calibration& c);

// The checks of load_calibration applied to a calibration in memory (as if written to `file`).
std::optional<CalibrationError> validate_calibration(const Calibration& c,
                                                    const std::filesystem::path& file);

// Validates first (a calibration above its limits is never written), then replaces atomically:
// temp file, fsync, rename, fsync the folder. Empty string = written; else why not.
std::string save_calibration(const std::filesystem::path& file, const Calibration& c);

// Current UTC time as ISO 8601 ("2026-12-13T06:30:00Z"), for the date fields.
std::string utc_now_iso8601();

}  // namespace calibration
