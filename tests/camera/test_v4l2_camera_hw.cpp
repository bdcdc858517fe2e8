// Hardware acceptance: a real V4L2 capture device (CELL_V4L2_DEVICE, else the first /dev/video*
// that captures video) opened through the ordinary camera API, frames grabbed, closed and opened
// again. Where the machine has none it prints "SKIPPED: ..." and exits 77, which CTest reports as
// skipped (SKIP_RETURN_CODE).
#include <doctest/doctest.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include "cell/camera/camera_list.hpp"
#include "cell/camera/v4l2_camera.hpp"

using namespace cell::camera;
using plc_io::ns_from_ms;

namespace {

constexpr int kSkipped = 77;

std::string capture_device() {
  if (const char* chosen = std::getenv("CELL_V4L2_DEVICE")) return chosen;
  for (const V4l2DeviceInfo& d : list_v4l2_devices())
    if (d.video_capture) return d.path;
  return {};
}

void grab_frames(V4l2Camera& camera, int count) {
  std::uint64_t previous = 0;
  for (int i = 0; i < count; ++i) {
    Frame frame;
    const plc_io::IoStatus s = camera.grab(frame, ns_from_ms(3000));
    CAPTURE(i);
    REQUIRE_MESSAGE(s.ok(), s.message);
    CHECK(frame.image.type() == CV_8UC1);
    CHECK(frame.image.cols == camera.info().width);
    CHECK(frame.image.rows == camera.info().height);
    if (i > 0) CHECK(frame.sequence > previous);
    previous = frame.sequence;
  }
}

}  // namespace

TEST_CASE("a_v4l2_camera_delivers_mono8_frames_and_reopens") {
  const std::string device = capture_device();
  if (device.empty()) {
    std::printf("SKIPPED: no V4L2 capture device (/dev/video*) on this machine; set "
                "CELL_V4L2_DEVICE to choose one\n");
    std::fflush(stdout);
    std::_Exit(kSkipped);
  }
  MESSAGE("testing " << device);
  plc_io::SteadyClock clock;
  V4l2CameraConfig config;
  config.device = device;
  config.frame_timeout = ns_from_ms(3000);
  V4l2Camera camera(config, clock);
  plc_io::IoStatus s = camera.open();
  REQUIRE_MESSAGE(s.ok(), s.message);
  CHECK(camera.info().width > 0);
  grab_frames(camera, 10);
  camera.close();
  Frame frame;
  CHECK(camera.grab(frame, 0).code == plc_io::IoCode::not_open);
  s = camera.open();
  REQUIRE_MESSAGE(s.ok(), s.message);
  grab_frames(camera, 5);
  CHECK(camera.stats().opens == 2);
}
