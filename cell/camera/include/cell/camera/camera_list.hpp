#pragma once
// What cameras this machine can see: Aravis (GigE Vision, USB3 Vision) and V4L2 devices, for
// `cell cameras` and for an operator writing a line file.
#include <string>
#include <vector>

namespace cell::camera {

struct AravisDeviceInfo {
  std::string id;  // what camera.aravis.device_id takes
  std::string vendor;
  std::string model;
  std::string serial;
  std::string protocol;     // "GigEVision", "USB3Vision"
  std::string physical_id;  // MAC address or USB bus id
  std::string address;      // IP address (GigE)
};

struct V4l2DeviceInfo {
  std::string path;  // what camera.v4l2.device takes
  std::string card;  // VIDIOC_QUERYCAP's card name
  std::string driver;
  std::string bus;
  bool video_capture = false;  // the node captures video (metadata nodes do not)
  std::string error;           // why it could not be queried (permissions, busy); else empty
};

// Runs Aravis discovery: GigE Vision broadcasts on every interface, USB3 Vision enumerates USB.
std::vector<AravisDeviceInfo> list_aravis_devices();
// The /dev/video* nodes in `dev_dir`, in number order, each queried with VIDIOC_QUERYCAP.
std::vector<V4l2DeviceInfo> list_v4l2_devices(const std::string& dev_dir = "/dev");

}  // namespace cell::camera
