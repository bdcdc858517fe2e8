#pragma once
// Guarded image reading: the header is parsed here, by us, and the size checked BEFORE the
// decoder runs. A 100-byte PNG can declare 30000x30000 pixels and make cv::imread allocate
// gigabytes; OpenCV's own pixel limit is read from the environment only once, at library load.
#include <cstdint>
#include <filesystem>
#include <string>

#include <opencv2/core.hpp>

#include "safe_input/expected.hpp"

namespace safe_input {

struct ImageLimits {
  std::uintmax_t max_file_bytes = 32u * 1024u * 1024u;
  int max_side_px = 8192;
  std::int64_t max_pixels = 4096 * 4096;  // 16 Mpx, 16 MiB as 8-bit gray
};

struct ImageHeader {
  std::string format;  // "png", "pgm", "jpeg"
  int width = 0;
  int height = 0;
  int bit_depth = 8;
  int channels = 1;
};

// Reads only the first bytes of the file. The error says what was found.
Expected<ImageHeader, std::string> read_image_header(const std::filesystem::path& file);

enum class ColorPolicy { require_gray, convert_to_gray };

// Header check against limits, then decode, then confirm the decoded size matches the header.
// The result is CV_8UC1. The error names what was expected and what was found.
Expected<cv::Mat, std::string> read_gray_image(const std::filesystem::path& file,
                                               const ImageLimits& limits = {},
                                               ColorPolicy color = ColorPolicy::convert_to_gray);

}  // namespace safe_input
