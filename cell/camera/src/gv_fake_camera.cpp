#include "cell/camera/gv_fake_camera.hpp"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <fstream>
#include <mutex>
#include <stdexcept>

#include <arv.h>
#include <fmt/format.h>

#include "cell/camera/pixel_format.hpp"
#include "cell/camera/private_network.hpp"

namespace cell::camera {

namespace {

constexpr const char* kInterface = "127.0.0.1";
constexpr const char* kLostRatioProperty = "gvsp-lost-ratio";  // a share of packets, 0..1

// The fake camera's own GenICam description with more PixelFormat entries. Aravis's fake camera
// computes PayloadSize from the format's bits per pixel, which the PFNC code carries.
std::string genicam_with_formats(const std::vector<std::string>& names) {
  ArvFakeCamera* probe = arv_fake_camera_new("PROBE");
  size_t size = 0;
  const char* xml = arv_fake_camera_get_genicam_xml(probe, &size);
  std::string text(xml, size);
  g_object_unref(probe);
  const std::size_t enumeration = text.find("<Enumeration Name=\"PixelFormat\"");
  const std::size_t end = text.find("<pValue>PixelFormatRegister</pValue>", enumeration);
  if (enumeration == std::string::npos || end == std::string::npos)
    throw std::runtime_error("fake camera: its GenICam description has no PixelFormat");
  std::string entries;
  for (const std::string& name : names) {
    const PixelFormat* f = find_pixel_format(name);
    if (f == nullptr) throw std::invalid_argument("fake camera: unknown pixel format '" + name + "'");
    if (text.find("<EnumEntry Name=\"" + name + "\"") != std::string::npos) continue;
    entries += fmt::format("<EnumEntry Name=\"{}\" NameSpace=\"Standard\"><Value>{}</Value></EnumEntry>\n",
                           name, f->pfnc);
  }
  text.insert(end, entries);
  return text;
}

std::string write_temp_file(const std::string& contents) {
  char path[] = "/tmp/cell-fake-camera-XXXXXX.xml";
  const int fd = ::mkstemps(path, 4);
  if (fd < 0) throw std::runtime_error("fake camera: cannot write its GenICam description");
  ::close(fd);
  std::ofstream(path) << contents;
  return path;
}

}  // namespace

FakeFill mono8_fill(Mono8Draw draw) {
  return [draw = std::move(draw)](FakeFrame& frame) {
    if (frame.pixel_format != ARV_PIXEL_FORMAT_MONO_8) {
      std::fill(frame.data, frame.data + frame.size, std::uint8_t{0});
      return;
    }
    cv::Mat image(frame.height, frame.width, CV_8UC1, frame.data);
    draw(frame.index, frame.timestamp_ns, image);
  };
}

struct GvFakeCamera::Impl {
  GvFakeCameraConfig config;
  ArvGvFakeCamera* gv = nullptr;
  std::string genicam_file;
  std::mutex fill_mutex;
  FakeFill fill;
  std::atomic<std::uint64_t> filled{0};

  static void on_fill(ArvBuffer* buffer, void* data, guint32 /*exposure_us*/, guint32 /*gain*/,
                      ArvPixelFormat pixel_format);
};

void GvFakeCamera::Impl::on_fill(ArvBuffer* buffer, void* data, guint32, guint32,
                                 ArvPixelFormat pixel_format) {
  auto* self = static_cast<Impl*>(data);
  FakeFrame frame;
  frame.index = self->filled.fetch_add(1);
  frame.frame_id = arv_buffer_get_frame_id(buffer);
  frame.timestamp_ns = arv_buffer_get_timestamp(buffer);
  frame.width = arv_buffer_get_image_width(buffer);
  frame.height = arv_buffer_get_image_height(buffer);
  frame.pixel_format = pixel_format;
  // The buffer's size reads 0 while the camera fills it; it was allocated for PayloadSize.
  const std::size_t payload = static_cast<std::size_t>(frame.width) *
                              static_cast<std::size_t>(frame.height) *
                              ARV_PIXEL_FORMAT_BIT_PER_PIXEL(pixel_format) / 8;
  const PixelFormat* format = find_pixel_format(pixel_format);
  frame.size = format ? std::min(payload, row_bytes(*format, frame.width) *
                                              static_cast<std::size_t>(frame.height))
                      : payload;
  frame.data = static_cast<std::uint8_t*>(const_cast<void*>(arv_buffer_get_data(buffer, nullptr)));
  std::lock_guard lock(self->fill_mutex);
  if (self->fill) self->fill(frame);
  arv_buffer_set_timestamp(buffer, frame.timestamp_ns);
}

GvFakeCamera::GvFakeCamera(GvFakeCameraConfig config, FakeFill fill)
    : impl_(std::make_unique<Impl>()) {
  if (const std::string why = check_loopback_only(); !why.empty())
    throw std::runtime_error("fake camera refuses to run outside a private network namespace: " + why);
  Impl& m = *impl_;
  m.config = std::move(config);
  m.fill = std::move(fill);
  if (!m.config.extra_pixel_formats.empty())
    m.genicam_file = write_temp_file(genicam_with_formats(m.config.extra_pixel_formats));
  m.gv = arv_gv_fake_camera_new_full(kInterface, m.config.serial.c_str(),
                                     m.genicam_file.empty() ? nullptr : m.genicam_file.c_str());
  if (m.gv == nullptr || !arv_gv_fake_camera_is_running(m.gv)) {
    if (m.gv) g_object_unref(m.gv);
    if (!m.genicam_file.empty()) std::remove(m.genicam_file.c_str());
    throw std::runtime_error("fake camera: cannot serve GigE Vision on 127.0.0.1 (port 3956 in use?)");
  }
  if (m.config.lost_packet_ratio > 0) {
    if (g_object_class_find_property(G_OBJECT_GET_CLASS(m.gv), kLostRatioProperty) == nullptr) {
      g_object_unref(m.gv);
      throw std::runtime_error("fake camera: this Aravis cannot drop packets (no gvsp-lost-ratio)");
    }
    g_object_set(m.gv, kLostRatioProperty, m.config.lost_packet_ratio, nullptr);
  }
  arv_fake_camera_set_fill_pattern(arv_gv_fake_camera_get_fake_camera(m.gv), &Impl::on_fill, &m);
}

GvFakeCamera::~GvFakeCamera() {
  g_object_unref(impl_->gv);  // stops and joins the camera's thread
  if (!impl_->genicam_file.empty()) std::remove(impl_->genicam_file.c_str());
}

std::string GvFakeCamera::device_id() const { return "Aravis-Fake-" + impl_->config.serial; }

void GvFakeCamera::set_fill(FakeFill fill) {
  std::lock_guard lock(impl_->fill_mutex);
  impl_->fill = std::move(fill);
}

std::uint64_t GvFakeCamera::frames_filled() const { return impl_->filled.load(); }

}  // namespace cell::camera
