#include "cell/camera/camera_list.hpp"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>

#include <arv.h>

namespace cell::camera {

namespace {

std::string text(const char* s) { return s ? s : ""; }

template <std::size_t N>
std::string field(const __u8 (&bytes)[N]) {
  const auto* begin = reinterpret_cast<const char*>(bytes);
  return std::string(begin, strnlen(begin, N));
}

// "/dev/video12" -> 12, for number order (video10 after video9).
long node_number(const std::string& name) {
  return std::strtol(name.c_str() + std::strlen("video"), nullptr, 10);
}

V4l2DeviceInfo query(const std::string& path) {
  V4l2DeviceInfo info;
  info.path = path;
  const int fd = ::open(path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    info.error = std::strerror(errno);
    return info;
  }
  v4l2_capability cap{};
  if (::ioctl(fd, VIDIOC_QUERYCAP, &cap) != 0) {
    info.error = std::string("VIDIOC_QUERYCAP: ") + std::strerror(errno);
  } else {
    info.card = field(cap.card);
    info.driver = field(cap.driver);
    info.bus = field(cap.bus_info);
    const __u32 caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
    info.video_capture = (caps & (V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_VIDEO_CAPTURE_MPLANE)) != 0;
  }
  ::close(fd);
  return info;
}

}  // namespace

std::vector<AravisDeviceInfo> list_aravis_devices() {
  arv_update_device_list();
  std::vector<AravisDeviceInfo> devices;
  const unsigned n = arv_get_n_devices();
  for (unsigned i = 0; i < n; ++i) {
    devices.push_back({text(arv_get_device_id(i)), text(arv_get_device_vendor(i)),
                       text(arv_get_device_model(i)), text(arv_get_device_serial_nbr(i)),
                       text(arv_get_device_protocol(i)), text(arv_get_device_physical_id(i)),
                       text(arv_get_device_address(i))});
  }
  return devices;
}

std::vector<V4l2DeviceInfo> list_v4l2_devices(const std::string& dev_dir) {
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(dev_dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("video", 0) == 0 && name.size() > 5 &&
        std::all_of(name.begin() + 5, name.end(), [](char c) { return c >= '0' && c <= '9'; }))
      names.push_back(name);
  }
  std::sort(names.begin(), names.end(),
            [](const std::string& a, const std::string& b) { return node_number(a) < node_number(b); });
  std::vector<V4l2DeviceInfo> devices;
  for (const std::string& name : names) devices.push_back(query(dev_dir + "/" + name));
  return devices;
}

}  // namespace cell::camera
