#pragma once
// Camera pixel formats the cell accepts, and their conversion to 8-bit gray. Pure: no I/O.
//
// Values are the GenICam Pixel Format Naming Convention (PFNC) codes GigE Vision and USB3 Vision
// cameras report (bits 16-23 hold the bits per pixel). Conversions keep the most significant 8 bits
// of each pixel (a 12-bit 0xABC becomes 0xAB); a Bayer mosaic is interpolated to colour and then
// weighted to gray (OpenCV's demosaic, ITU-R BT.601 weights).
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <opencv2/core.hpp>

namespace cell::camera {

enum class PixelPacking {
  mono8,           // one byte per pixel
  unpacked16,      // one little-endian 16-bit word per pixel, value in the low `bits` bits
  gige_packed,     // GigE Vision "Mono10Packed"/"Mono12Packed": 2 pixels in 3 bytes, the high
                   // 8 bits of each in bytes 0 and 2, their low bits in byte 1 (pixel 0 at bit 0)
  pfnc_lsb_packed  // PFNC "Mono10p"/"Mono12p": a little-endian bit stream, pixel 0 in bit 0 up
};

// The colour filter of a Bayer sensor, named as GenICam names it: the colours of the first two
// pixels of the first row.
enum class BayerPattern { none, rg, gr, gb, bg };

struct PixelFormat {
  std::uint32_t pfnc = 0;
  const char* name = "";
  PixelPacking packing = PixelPacking::mono8;
  int bits = 8;  // significant bits per pixel
  BayerPattern bayer = BayerPattern::none;
};

// Every format the cell converts, Mono8 first.
const std::vector<PixelFormat>& supported_pixel_formats();
// nullptr when the cell does not convert it.
const PixelFormat* find_pixel_format(std::uint32_t pfnc);
const PixelFormat* find_pixel_format(std::string_view name);
// "Mono8, Mono10, ..." for error messages.
std::string supported_pixel_format_names();

// Bytes of one row of `width` pixels without padding (packed formats round up to whole bytes).
std::size_t row_bytes(const PixelFormat& format, int width);

// Converts a width x height image whose rows start `stride` bytes apart (>= row_bytes) into a new
// CV_8UC1 image. Returns false, with `why`, when `size` is too small for it.
bool convert_to_mono8(const PixelFormat& format, const std::uint8_t* data, std::size_t size,
                      int width, int height, std::size_t stride, cv::Mat& out, std::string& why);

// Converts a decoded image (OpenCV's 8- or 16-bit, 1/3/4-channel BGR(A) or gray) to CV_8UC1
// (16 bit: divided by 256, rounded); empty for anything else.
cv::Mat to_mono8(const cv::Mat& image);

}  // namespace cell::camera
