#pragma once
// Chooses the camera backend from configuration: "aravis", "video" or "sim".
// The simulated camera lives in cell/sim, which sits above this library, so the caller passes a
// factory for it; make_camera never builds a simulator itself.
#include <functional>
#include <memory>
#include <string>

#include "cell/camera/aravis_camera.hpp"
#include "cell/camera/camera.hpp"
#include "cell/camera/video_capture_camera.hpp"
#include "plc_io/clock.hpp"

namespace cell::camera {

struct CameraConfig {
  std::string kind = "sim";  // aravis | video | sim
  AravisCameraConfig aravis;  // used when kind == "aravis"
  VideoCaptureConfig video;   // used when kind == "video"
};

using SimCameraFactory = std::function<std::unique_ptr<Camera>()>;

// Start-up configuration error: throws std::invalid_argument with the key and what was expected
// ("camera.kind: expected aravis, video or sim, got 'x'"; "camera.aravis.width: ..."). The camera
// is returned configured, not open.
std::unique_ptr<Camera> make_camera(const CameraConfig& config, plc_io::Clock& clock,
                                    const SimCameraFactory& make_sim = {});

}  // namespace cell::camera
