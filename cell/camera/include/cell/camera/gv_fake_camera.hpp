#pragma once
// Aravis's GigE Vision fake camera (ArvGvFakeCamera) served in this process on 127.0.0.1, with the
// image of every frame drawn by a callback: frames travel over real GVCP/GVSP on loopback to the
// ordinary camera API (AravisCamera, device id device_id()). For tests, benchmarks and the
// simulated line over GigE Vision (plug the simulator's renderer in with mono8_fill).
//
// It refuses to start unless lo is the only interface visible (private_network.hpp): discovery
// broadcasts on every interface.
//
// The callback runs on the fake camera's own thread, once per frame, under Aravis's lock; it must
// fill the whole payload and may change the frame's timestamp (the camera's clock, ns; by default
// the host's CLOCK_REALTIME when the frame was started).
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "plc_io/clock.hpp"

namespace cell::camera {

struct FakeFrame {
  std::uint64_t index = 0;     // 0, 1, 2, ...: frames this fake camera has made
  std::uint64_t frame_id = 0;  // the GVSP block id the frame carries
  std::uint64_t timestamp_ns = 0;
  int width = 0;
  int height = 0;
  std::uint32_t pixel_format = 0;  // PFNC code the camera is set to
  std::uint8_t* data = nullptr;    // the payload: rows of row_bytes(format, width), no padding
  std::size_t size = 0;
};
using FakeFill = std::function<void(FakeFrame&)>;
using Mono8Draw = std::function<void(std::uint64_t index, std::uint64_t timestamp_ns, cv::Mat& image)>;

// Adapts a drawing of a width x height CV_8UC1 image to a fill (Mono8 only; other formats are
// left black). The image handed to `draw` is the payload itself: no copy.
FakeFill mono8_fill(Mono8Draw draw);

struct GvFakeCameraConfig {
  std::string serial = "CELL01";  // device id "Aravis-Fake-<serial>"
  // Pixel formats (names from supported_pixel_formats()) offered besides the fake camera's own
  // (Mono8, Mono16, Bayer*8, RGB8): its GenICam description is extended to list them.
  std::vector<std::string> extra_pixel_formats;
  double lost_packet_ratio = 0.0;  // the fake drops this share of GVSP packets
};

class GvFakeCamera {
 public:
  // Throws std::runtime_error when other interfaces than lo are visible or the camera cannot bind.
  explicit GvFakeCamera(GvFakeCameraConfig config = {}, FakeFill fill = {});
  GvFakeCamera(const GvFakeCamera&) = delete;
  GvFakeCamera& operator=(const GvFakeCamera&) = delete;
  ~GvFakeCamera();

  std::string device_id() const;
  // An empty fill leaves the payload as it is (zeros at first).
  void set_fill(FakeFill fill);
  std::uint64_t frames_filled() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cell::camera
