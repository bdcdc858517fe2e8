#include "cell/camera/make_camera.hpp"

#include <stdexcept>

#include <fmt/format.h>

#include "cell/camera/recorded_belt.hpp"

namespace cell::camera {

namespace {

constexpr const char* kKinds = "sim, aravis, v4l2 or file";

void require_valid(const char* section, const std::string& problem) {
  if (!problem.empty()) throw std::invalid_argument(fmt::format("camera.{}.{}", section, problem));
}

bool is_live(CameraKind kind) { return kind == CameraKind::aravis || kind == CameraKind::v4l2; }

std::unique_ptr<Camera> wrap(const CameraConfig& config, std::unique_ptr<Camera> camera) {
  if (!config.reconnect) return camera;
  return std::make_unique<ReconnectingCamera>(std::move(camera), config.reconnect_policy);
}

}  // namespace

const char* to_string(CameraKind kind) {
  switch (kind) {
    case CameraKind::sim: return "sim";
    case CameraKind::aravis: return "aravis";
    case CameraKind::v4l2: return "v4l2";
    case CameraKind::file: return "file";
  }
  return "?";
}

std::optional<CameraKind> camera_kind_from(std::string_view name) {
  for (CameraKind k : {CameraKind::sim, CameraKind::aravis, CameraKind::v4l2, CameraKind::file})
    if (name == to_string(k)) return k;
  return std::nullopt;
}

CameraConfig parse_camera_shorthand(std::string_view text, CameraConfig base) {
  const std::size_t colon = text.find(':');
  const std::string_view kind_text = text.substr(0, colon);
  const std::string arg(colon == std::string_view::npos ? std::string_view{} : text.substr(colon + 1));
  const std::optional<CameraKind> kind = camera_kind_from(kind_text);
  if (!kind)
    throw std::invalid_argument(fmt::format(
        "--camera: expected KIND[:ARG] with KIND one of {}, got '{}'", kKinds, std::string(text)));
  base.kind = *kind;
  switch (*kind) {
    case CameraKind::sim:
      if (colon != std::string_view::npos)
        throw std::invalid_argument("--camera: sim takes no argument, got 'sim:" + arg + "'");
      break;
    case CameraKind::aravis: base.aravis.device_id = arg; break;  // empty: the first found
    case CameraKind::v4l2:
      if (v4l2_device_path(arg).empty())
        throw std::invalid_argument(fmt::format(
            "--camera: v4l2 expects a device path or index (v4l2:/dev/video0, v4l2:0), got '{}'",
            std::string(text)));
      base.v4l2.device = arg;
      break;
    case CameraKind::file:
      if (arg.empty())
        throw std::invalid_argument("--camera: file expects a path (file:PATH), got 'file'");
      base.file.path = arg;
      break;
  }
  return base;
}

void validate(const CameraConfig& config) {
  switch (config.kind) {
    case CameraKind::aravis: require_valid("aravis", check_config(config.aravis)); break;
    case CameraKind::v4l2: require_valid("v4l2", check_config(config.v4l2)); break;
    case CameraKind::file: require_valid("file", check_config(config.file)); break;
    case CameraKind::sim: break;
  }
  if (is_live(config.kind) && config.reconnect)
    require_valid("reconnect", check_config(config.reconnect_policy));
}

std::unique_ptr<Camera> make_camera(const CameraConfig& config, plc_io::Clock& clock,
                                    const SimCameraFactory& make_sim) {
  validate(config);
  switch (config.kind) {
    case CameraKind::aravis:
      return wrap(config, std::make_unique<AravisCamera>(config.aravis, clock));
    case CameraKind::v4l2: return wrap(config, std::make_unique<V4l2Camera>(config.v4l2, clock));
    case CameraKind::file: return std::make_unique<FileCamera>(config.file, clock);
    case CameraKind::sim: break;
  }
  if (!make_sim)
    throw std::invalid_argument(
        "camera.kind: 'sim' needs the simulated line, which this program was not given");
  auto camera = make_sim();
  if (!camera) throw std::invalid_argument("camera.kind: the simulated line gave no camera");
  return camera;
}

std::unique_ptr<plc_io::BeltPosition> make_recorded_belt(const CameraConfig& config) {
  if (config.kind != CameraKind::file) return nullptr;
  validate(config);
  const Footage footage = resolve_footage(config.file);
  if (footage.sidecar.empty()) return nullptr;
  std::vector<SidecarRecord> records = read_sidecar(footage.sidecar);
  if (!records.front().belt_travel_mm) return nullptr;
  return std::make_unique<RecordedBelt>(std::move(records));
}

}  // namespace cell::camera
