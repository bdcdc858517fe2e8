#pragma once
// Guarded image reading. Each file is read once into memory (at most its size limit); the header
// is parsed from that buffer, by us, and the format, size, depth and channels checked BEFORE a
// decoder runs; then the same buffer is decoded (cv::imdecode). A 100-byte PNG can declare
// 30000x30000 pixels and make a decoder allocate gigabytes; OpenCV's own pixel limit is read from
// the environment only once, at library load (apply_opencv_pixel_limit sets it for the process).
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>

#include <opencv2/core.hpp>

#include "safe_input/expected.hpp"

namespace safe_input {

struct ImageLimits {
  std::uintmax_t max_file_bytes = 32u * 1024u * 1024u;
  int max_side_px = 8192;
  std::int64_t max_pixels = 4096 * 4096;  // 16 Mpx, 16 MiB as 8-bit gray
  bool lossless_only = false;             // refuse JPEG (before decoding it)
};

struct ImageHeader {
  std::string format;  // "png", "pgm", "jpeg"
  int width = 0;
  int height = 0;
  int bit_depth = 8;
  int channels = 1;
};

// Parses the header of an image held in memory. The error says what was found.
Expected<ImageHeader, std::string> parse_image_header(std::span<const unsigned char> bytes);
// Reads the file (at most 32 MiB) and parses its header.
Expected<ImageHeader, std::string> read_image_header(const std::filesystem::path& file);

enum class ColorPolicy { require_gray, convert_to_gray };

// One read of the file, the header checked against the limits, then the same bytes decoded and
// the decoded size confirmed against the header. The result is CV_8UC1. The error reads
// "EXPECTED, got FOUND".
Expected<cv::Mat, std::string> read_gray_image(const std::filesystem::path& file,
                                               const ImageLimits& limits = {},
                                               ColorPolicy color = ColorPolicy::convert_to_gray);

// OpenCV reads OPENCV_IO_MAX_IMAGE_PIXELS once, in a static initialiser of libopencv_imgcodecs
// (that is, before main), and has no call to change it afterwards. So, when the variable is unset
// or above `max_pixels`, this sets it and re-executes the program (/proc/self/exe, same argv):
// call it first thing in main. It returns when no re-execution was needed, or when it failed (the
// reason is returned; our own header check still guards every read).
std::string apply_opencv_pixel_limit(char** argv, std::int64_t max_pixels = ImageLimits{}.max_pixels);

}  // namespace safe_input
