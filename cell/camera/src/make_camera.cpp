#include "cell/camera/make_camera.hpp"

#include <stdexcept>

#include <fmt/format.h>

namespace cell::camera {

namespace {

void require_valid(const std::string& section, const std::string& problem) {
  if (!problem.empty()) throw std::invalid_argument(fmt::format("camera.{}.{}", section, problem));
}

}  // namespace

std::unique_ptr<Camera> make_camera(const CameraConfig& config, plc_io::Clock& clock,
                                    const SimCameraFactory& make_sim) {
  if (config.kind == "aravis") {
    require_valid("aravis", check_config(config.aravis));
    return std::make_unique<AravisCamera>(config.aravis, clock);
  }
  if (config.kind == "video") {
    require_valid("video", check_config(config.video));
    return std::make_unique<VideoCaptureCamera>(config.video, clock);
  }
  if (config.kind == "sim") {
    if (!make_sim) throw std::invalid_argument("camera.kind: 'sim' needs the simulated line, which this program was not given");
    auto camera = make_sim();
    if (!camera) throw std::invalid_argument("camera.kind: the simulated line gave no camera");
    return camera;
  }
  throw std::invalid_argument(
      fmt::format("camera.kind: expected aravis, video or sim, got '{}'", config.kind));
}

}  // namespace cell::camera
