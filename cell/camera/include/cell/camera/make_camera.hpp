#pragma once
// Chooses the camera backend from configuration: kind aravis, v4l2, file or sim.
// The simulated camera lives in cell/sim, which sits above this library, so the caller passes a
// factory for it; make_camera never builds a simulator itself.
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "cell/camera/aravis_camera.hpp"
#include "cell/camera/camera.hpp"
#include "cell/camera/file_camera.hpp"
#include "cell/camera/reconnecting_camera.hpp"
#include "cell/camera/v4l2_camera.hpp"
#include "plc_io/belt_position.hpp"
#include "plc_io/clock.hpp"

namespace cell::camera {

enum class CameraKind { sim, aravis, v4l2, file };

const char* to_string(CameraKind kind);
std::optional<CameraKind> camera_kind_from(std::string_view name);

// One plain struct for the line file's camera section: the kind and its own settings.
struct CameraConfig {
  CameraKind kind = CameraKind::sim;
  AravisCameraConfig aravis;  // kind aravis
  V4l2CameraConfig v4l2;      // kind v4l2
  FileCameraConfig file;      // kind file
  // Live kinds (aravis, v4l2) are wrapped in a ReconnectingCamera unless this is false.
  bool reconnect = true;
  ReconnectPolicy reconnect_policy;
};

// The `--camera KIND:ARG` shorthand, applied over `base` (only the kind and its source change):
//   sim | aravis | aravis:DEVICE_ID | v4l2:/dev/videoN | v4l2:N | file:PATH
// Throws std::invalid_argument starting "--camera:" and saying what was expected.
CameraConfig parse_camera_shorthand(std::string_view text, CameraConfig base = {});

// Start-up check of the chosen kind's section; throws std::invalid_argument naming the key
// ("camera.aravis.width: expected > 0 pixels, got 0").
void validate(const CameraConfig& config);

using SimCameraFactory = std::function<std::unique_ptr<Camera>()>;

// Validates, then builds the camera, configured, not open. Kind file also resolves the footage
// and reads its sidecar (errors name the path and line).
std::unique_ptr<Camera> make_camera(const CameraConfig& config, plc_io::Clock& clock,
                                    const SimCameraFactory& make_sim = {});

// For kind file whose sidecar records the belt: a RecordedBelt over it; nullptr otherwise (the
// line's configured encoder or speed then gives the belt).
std::unique_ptr<plc_io::BeltPosition> make_recorded_belt(const CameraConfig& config);

}  // namespace cell::camera
