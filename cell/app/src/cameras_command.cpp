// `cell cameras`: the cameras this machine can see, for writing a line file's camera section:
// Aravis devices (GigE Vision, USB3 Vision) and V4L2 devices.
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cell/app/commands.hpp"
#include "cell/camera/camera_list.hpp"

namespace cell::app {
namespace {

struct CamerasOptions {
  bool json = false;
  bool no_aravis = false;
  std::string dev_dir = "/dev";
};

nlohmann::json to_json(const std::vector<camera::AravisDeviceInfo>& aravis,
                       const std::vector<camera::V4l2DeviceInfo>& v4l2) {
  nlohmann::json out{{"aravis", nlohmann::json::array()}, {"v4l2", nlohmann::json::array()}};
  for (const auto& d : aravis)
    out["aravis"].push_back({{"id", d.id}, {"vendor", d.vendor}, {"model", d.model},
                             {"serial", d.serial}, {"protocol", d.protocol},
                             {"physical_id", d.physical_id}, {"address", d.address}});
  for (const auto& d : v4l2)
    out["v4l2"].push_back({{"path", d.path}, {"card", d.card}, {"driver", d.driver}, {"bus", d.bus},
                           {"video_capture", d.video_capture}, {"error", d.error}});
  return out;
}

void print_table(const std::vector<camera::AravisDeviceInfo>& aravis,
                 const std::vector<camera::V4l2DeviceInfo>& v4l2, bool searched_aravis) {
  std::cout << "Aravis (GigE Vision / USB3 Vision): camera: aravis:ID\n";
  if (!searched_aravis) std::cout << "  (not searched)\n";
  else if (aravis.empty()) std::cout << "  none found\n";
  for (const auto& d : aravis)
    std::cout << fmt::format("  {}\n    vendor {}, model {}, serial {}, {} {} {}\n", d.id, d.vendor,
                             d.model, d.serial, d.protocol, d.address, d.physical_id);
  std::cout << "V4L2: camera: v4l2:PATH\n";
  if (v4l2.empty()) std::cout << "  none found\n";
  for (const auto& d : v4l2) {
    if (!d.error.empty()) {
      std::cout << fmt::format("  {}  (cannot query: {})\n", d.path, d.error);
      continue;
    }
    std::cout << fmt::format("  {}  {}  [{} {}]{}\n", d.path, d.card, d.driver, d.bus,
                             d.video_capture ? "" : "  (no video capture: metadata node)");
  }
}

}  // namespace

void add_cameras_command(CLI::App& cli) {
  auto options = std::make_shared<CamerasOptions>();
  CLI::App* cmd = cli.add_subcommand(
      "cameras", "List the cameras this machine sees: Aravis (GigE Vision, USB3 Vision) and V4L2");
  cmd->add_flag("--json", options->json, "One JSON object: {aravis: [...], v4l2: [...]}");
  cmd->add_flag("--no-aravis", options->no_aravis,
                "Skip Aravis discovery (it broadcasts on every network interface)");
  cmd->add_option("--dev", options->dev_dir, "Where the V4L2 nodes are")->capture_default_str();
  cmd->callback([options] {
    const auto aravis = options->no_aravis ? std::vector<camera::AravisDeviceInfo>{}
                                           : camera::list_aravis_devices();
    const auto v4l2 = camera::list_v4l2_devices(options->dev_dir);
    if (options->json)
      std::cout << to_json(aravis, v4l2).dump(2) << '\n';
    else
      print_table(aravis, v4l2, !options->no_aravis);
  });
}

}  // namespace cell::app
