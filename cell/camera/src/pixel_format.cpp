#include "cell/camera/pixel_format.hpp"

#include <algorithm>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

namespace cell::camera {

namespace {

using P = PixelPacking;
using B = BayerPattern;

// PFNC codes (GenICam Pixel Format Naming Convention 2.x; GigE Vision 2.x, table "pixel formats").
// Aravis 0.8 has no names for the PFNC "p" formats (Mono10p 0x010A0046, Mono12p 0x010C0047).
const std::vector<PixelFormat> kFormats = {
    {0x01080001u, "Mono8", P::mono8, 8, B::none},
    {0x01100003u, "Mono10", P::unpacked16, 10, B::none},
    {0x010C0004u, "Mono10Packed", P::gige_packed, 10, B::none},
    {0x010A0046u, "Mono10p", P::pfnc_lsb_packed, 10, B::none},
    {0x01100005u, "Mono12", P::unpacked16, 12, B::none},
    {0x010C0006u, "Mono12Packed", P::gige_packed, 12, B::none},
    {0x010C0047u, "Mono12p", P::pfnc_lsb_packed, 12, B::none},
    {0x01100025u, "Mono14", P::unpacked16, 14, B::none},
    {0x01100007u, "Mono16", P::unpacked16, 16, B::none},
    {0x01080008u, "BayerGR8", P::mono8, 8, B::gr},
    {0x01080009u, "BayerRG8", P::mono8, 8, B::rg},
    {0x0108000Au, "BayerGB8", P::mono8, 8, B::gb},
    {0x0108000Bu, "BayerBG8", P::mono8, 8, B::bg},
    {0x0110000Cu, "BayerGR10", P::unpacked16, 10, B::gr},
    {0x0110000Du, "BayerRG10", P::unpacked16, 10, B::rg},
    {0x0110000Eu, "BayerGB10", P::unpacked16, 10, B::gb},
    {0x0110000Fu, "BayerBG10", P::unpacked16, 10, B::bg},
    {0x01100010u, "BayerGR12", P::unpacked16, 12, B::gr},
    {0x01100011u, "BayerRG12", P::unpacked16, 12, B::rg},
    {0x01100012u, "BayerGB12", P::unpacked16, 12, B::gb},
    {0x01100013u, "BayerBG12", P::unpacked16, 12, B::bg},
    {0x010C002Au, "BayerGR12Packed", P::gige_packed, 12, B::gr},
    {0x010C002Bu, "BayerRG12Packed", P::gige_packed, 12, B::rg},
    {0x010C002Cu, "BayerGB12Packed", P::gige_packed, 12, B::gb},
    {0x010C002Du, "BayerBG12Packed", P::gige_packed, 12, B::bg},
    {0x010A0052u, "BayerBG10p", P::pfnc_lsb_packed, 10, B::bg},
    {0x010A0054u, "BayerGB10p", P::pfnc_lsb_packed, 10, B::gb},
    {0x010A0056u, "BayerGR10p", P::pfnc_lsb_packed, 10, B::gr},
    {0x010A0058u, "BayerRG10p", P::pfnc_lsb_packed, 10, B::rg},
    {0x010C0053u, "BayerBG12p", P::pfnc_lsb_packed, 12, B::bg},
    {0x010C0055u, "BayerGB12p", P::pfnc_lsb_packed, 12, B::gb},
    {0x010C0057u, "BayerGR12p", P::pfnc_lsb_packed, 12, B::gr},
    {0x010C0059u, "BayerRG12p", P::pfnc_lsb_packed, 12, B::rg},
};

// Bits one pixel takes in the buffer (GigE Vision packed formats use 12 for 10-bit pixels too).
int container_bits(const PixelFormat& f) {
  switch (f.packing) {
    case P::mono8: return 8;
    case P::unpacked16: return 16;
    case P::gige_packed: return 12;
    case P::pfnc_lsb_packed: return f.bits;
  }
  return 8;
}

// OpenCV names a Bayer pattern by the 2x2 block that starts at its second row and column, GenICam
// by the first: GenICam RG (R G / G B) is OpenCV's BG.
int demosaic_to_gray_code(BayerPattern p) {
  switch (p) {
    case B::rg: return cv::COLOR_BayerBG2GRAY;
    case B::gr: return cv::COLOR_BayerGB2GRAY;
    case B::gb: return cv::COLOR_BayerGR2GRAY;
    case B::bg: return cv::COLOR_BayerRG2GRAY;
    case B::none: break;
  }
  return -1;
}

void unpacked16_row(const std::uint8_t* in, int width, int bits, std::uint8_t* out) {
  const int shift = bits - 8;
  const unsigned top = (1u << bits) - 1u;
  for (int x = 0; x < width; ++x) {
    const unsigned v = std::min<unsigned>(top, in[2 * x] | (static_cast<unsigned>(in[2 * x + 1]) << 8));
    out[x] = static_cast<std::uint8_t>(v >> shift);
  }
}

// Each pair of pixels is 3 bytes and bytes 0 and 2 hold their 8 most significant bits.
void gige_packed_row(const std::uint8_t* in, int width, std::uint8_t* out) {
  for (int x = 0; x < width; ++x) out[x] = in[(x / 2) * 3 + (x % 2) * 2];
}

// A little-endian bit stream of `bits`-bit pixels: pixel x starts at bit x * bits.
void lsb_packed_row(const std::uint8_t* in, std::size_t row_size, int width, int bits,
                    std::uint8_t* out) {
  const int shift = bits - 8;
  for (int x = 0; x < width; ++x) {
    const std::size_t bit = static_cast<std::size_t>(x) * static_cast<std::size_t>(bits);
    const std::size_t byte = bit / 8;
    std::uint32_t window = in[byte];
    if (byte + 1 < row_size) window |= static_cast<std::uint32_t>(in[byte + 1]) << 8;
    if (byte + 2 < row_size) window |= static_cast<std::uint32_t>(in[byte + 2]) << 16;
    const std::uint32_t v = (window >> (bit % 8)) & ((1u << bits) - 1u);
    out[x] = static_cast<std::uint8_t>(v >> shift);
  }
}

}  // namespace

const std::vector<PixelFormat>& supported_pixel_formats() { return kFormats; }

const PixelFormat* find_pixel_format(std::uint32_t pfnc) {
  const auto it = std::find_if(kFormats.begin(), kFormats.end(),
                               [pfnc](const PixelFormat& f) { return f.pfnc == pfnc; });
  return it == kFormats.end() ? nullptr : &*it;
}

const PixelFormat* find_pixel_format(std::string_view name) {
  const auto it = std::find_if(kFormats.begin(), kFormats.end(),
                               [name](const PixelFormat& f) { return name == f.name; });
  return it == kFormats.end() ? nullptr : &*it;
}

std::string supported_pixel_format_names() {
  std::string names;
  for (const PixelFormat& f : kFormats) names += (names.empty() ? "" : ", ") + std::string(f.name);
  return names;
}

std::size_t row_bytes(const PixelFormat& format, int width) {
  return (static_cast<std::size_t>(width) * static_cast<std::size_t>(container_bits(format)) + 7) /
         8;
}

bool convert_to_mono8(const PixelFormat& format, const std::uint8_t* data, std::size_t size,
                      int width, int height, std::size_t stride, cv::Mat& out, std::string& why) {
  const std::size_t row = row_bytes(format, width);
  if (width <= 0 || height <= 0 || stride < row || data == nullptr ||
      size < stride * static_cast<std::size_t>(height - 1) + row) {
    why = fmt::format("{} bytes cannot hold a {}x{} {} image", size, width, height, format.name);
    return false;
  }
  cv::Mat mono(height, width, CV_8UC1);
  for (int y = 0; y < height; ++y) {
    const std::uint8_t* in = data + stride * static_cast<std::size_t>(y);
    std::uint8_t* dst = mono.ptr<std::uint8_t>(y);
    switch (format.packing) {
      case P::mono8: std::copy(in, in + width, dst); break;
      case P::unpacked16: unpacked16_row(in, width, format.bits, dst); break;
      case P::gige_packed: gige_packed_row(in, width, dst); break;
      case P::pfnc_lsb_packed: lsb_packed_row(in, row, width, format.bits, dst); break;
    }
  }
  if (format.bayer == B::none) {
    out = mono;
  } else {
    cv::cvtColor(mono, out, demosaic_to_gray_code(format.bayer));
  }
  return true;
}

cv::Mat to_mono8(const cv::Mat& image) {
  cv::Mat eight = image;
  if (image.depth() == CV_16U) image.convertTo(eight, CV_8U, 1.0 / 256.0);
  cv::Mat mono;
  switch (eight.channels()) {
    case 1: mono = eight; break;
    case 3: cv::cvtColor(eight, mono, cv::COLOR_BGR2GRAY); break;
    case 4: cv::cvtColor(eight, mono, cv::COLOR_BGRA2GRAY); break;
    default: return {};
  }
  return mono.depth() == CV_8U ? mono : cv::Mat{};
}

}  // namespace cell::camera
