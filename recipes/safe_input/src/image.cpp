#include "safe_input/image.hpp"

#include <unistd.h>

#include <array>
#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <system_error>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace safe_input {
namespace {

using Bytes = std::span<const unsigned char>;
using HeaderResult = Expected<ImageHeader, std::string>;

constexpr std::uintmax_t header_read_limit = 32u * 1024u * 1024u;

std::uint32_t be32(Bytes b, std::size_t at) {
  return (std::uint32_t{b[at]} << 24) | (std::uint32_t{b[at + 1]} << 16) |
         (std::uint32_t{b[at + 2]} << 8) | std::uint32_t{b[at + 3]};
}
int be16(Bytes b, std::size_t at) { return (b[at] << 8) | b[at + 1]; }

// PNG: 8-byte signature, then the IHDR chunk must come first (PNG spec 5.2, 11.2.2).
HeaderResult png_header(Bytes b) {
  if (b.size() < 26 || b[12] != 'I' || b[13] != 'H' || b[14] != 'D' || b[15] != 'R')
    return std::string("a PNG with an IHDR chunk first, got a damaged header");
  const std::uint32_t w = be32(b, 16), h = be32(b, 20);
  if (w == 0 || h == 0 || w > 0x7fffffffu || h > 0x7fffffffu)
    return std::string("a PNG with a valid size, got " + std::to_string(w) + "x" + std::to_string(h));
  ImageHeader hd{"png", static_cast<int>(w), static_cast<int>(h), b[24], 1};
  switch (b[25]) {  // colour type
    case 0: hd.channels = 1; break;
    case 2: hd.channels = 3; break;
    case 3: hd.channels = 1; break;  // palette
    case 4: hd.channels = 2; break;
    case 6: hd.channels = 4; break;
    default: return std::string("a PNG with a valid colour type");
  }
  return hd;
}

// Netpbm P5: "P5" whitespace width whitespace height whitespace maxval; '#' comments run to the end
// of the line, which ends at LF or CR (as netpbm and OpenCV's reader take it).
HeaderResult pgm_header(Bytes b) {
  std::size_t i = 2;
  std::array<long long, 3> v{};
  for (auto& out : v) {
    while (i < b.size() && (std::isspace(b[i]) || b[i] == '#')) {
      if (b[i] == '#')
        while (i < b.size() && b[i] != '\n' && b[i] != '\r') ++i;
      else
        ++i;
    }
    if (i >= b.size() || !std::isdigit(b[i])) return std::string("a PGM with a valid header");
    long long n = 0;
    while (i < b.size() && std::isdigit(b[i]) && n < 1'000'000'000) n = n * 10 + (b[i++] - '0');
    out = n;
  }
  if (v[0] <= 0 || v[1] <= 0 || v[0] > 0x7fffffff || v[1] > 0x7fffffff || v[2] <= 0 || v[2] > 65535)
    return std::string("a PGM with a valid size and maxval");
  return ImageHeader{"pgm", static_cast<int>(v[0]), static_cast<int>(v[1]), v[2] > 255 ? 16 : 8, 1};
}

// Markers that stand alone, with no length field after them (ITU T.81 B.1.1.3, as libjpeg's
// next_marker/read_markers take them): TEM, RST0-7, SOI, EOI.
bool parameterless(int marker) { return marker == 0x01 || (marker >= 0xD0 && marker <= 0xD9); }

bool is_sof(int marker) {
  return marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC;
}

// JPEG: walk the marker segments from SOI to the first start-of-frame (ITU T.81 B.2.2), the way
// libjpeg's next_marker() finds markers: bytes before an 0xFF and stuffed FF 00 pairs are
// skipped (libjpeg warns and goes on), fill bytes (FF FF ...) are skipped (B.1.1.2).
HeaderResult jpeg_header(Bytes b) {
  std::size_t i = 2;  // past SOI
  for (;;) {
    int marker = 0;
    while (marker == 0) {
      while (i < b.size() && b[i] != 0xFF) ++i;
      while (i < b.size() && b[i] == 0xFF) ++i;
      if (i >= b.size()) return std::string("a JPEG with a frame header, got none before the end");
      marker = b[i++];  // 0: a stuffed FF 00, not a marker
    }
    if (marker == 0xD9) return std::string("a JPEG with a frame header, got the end of image first");
    if (marker == 0xDA) return std::string("a JPEG with a frame header, got a scan first");
    if (parameterless(marker)) continue;
    if (i + 2 > b.size()) return std::string("a JPEG with complete marker segments");
    const int len = be16(b, i);
    if (len < 2 || i + static_cast<std::size_t>(len) > b.size())
      return std::string("a JPEG with complete marker segments");
    if (is_sof(marker)) {
      if (len < 8) return std::string("a JPEG with a complete frame header");
      const int h = be16(b, i + 3), w = be16(b, i + 5);
      if (w == 0 || h == 0) return std::string("a JPEG with a valid size, got " + std::to_string(w) + "x" + std::to_string(h));
      return ImageHeader{"jpeg", w, h, b[i + 2], b[i + 7]};
    }
    i += static_cast<std::size_t>(len);
  }
}

std::string dims(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }

// The whole file, or why not: at most `max_bytes` (read once; a file that grew past its size
// since it was measured is refused, not cut).
Expected<std::vector<unsigned char>, std::string> read_file(const std::filesystem::path& file, std::uintmax_t max_bytes) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec))
    return std::string(std::filesystem::exists(file, ec) ? "a regular image file, got a directory or special file"
                                                         : "an existing image file, got none");
  const auto size = std::filesystem::file_size(file, ec);
  if (ec || size > max_bytes)
    return "an image file of at most " + std::to_string(max_bytes) + " bytes, got " +
           (ec ? ec.message() : std::to_string(size) + " bytes");
  std::ifstream in(file, std::ios::binary);
  if (!in) return std::string("a readable image file, got permission denied or an I/O error");
  std::vector<unsigned char> bytes(static_cast<std::size_t>(size) + 1);
  in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  bytes.resize(static_cast<std::size_t>(in.gcount()));
  if (bytes.size() > max_bytes)
    return "an image file of at most " + std::to_string(max_bytes) + " bytes, got a file that grew past it";
  return bytes;
}

std::string check_limits(const ImageHeader& h, const ImageLimits& limits, ColorPolicy color) {
  if (limits.lossless_only && h.format == "jpeg") return "a PNG or PGM (lossless) image, got a JPEG";
  const bool too_big = h.width > limits.max_side_px || h.height > limits.max_side_px ||
                       std::int64_t{h.width} * h.height > limits.max_pixels;
  if (too_big)
    return "an image of at most " + dims(limits.max_side_px, limits.max_side_px) + " and " +
           std::to_string(limits.max_pixels) + " pixels, got " + dims(h.width, h.height);
  if (h.bit_depth != 8) return "an 8-bit image, got " + std::to_string(h.bit_depth) + "-bit";
  if (color == ColorPolicy::require_gray && h.channels != 1)
    return "a single-channel (gray) image, got " + std::to_string(h.channels) + " channels";
  return "";
}

}  // namespace

Expected<ImageHeader, std::string> parse_image_header(std::span<const unsigned char> b) {
  static constexpr std::array<unsigned char, 8> kPng{0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  if (b.size() >= 8 && std::equal(kPng.begin(), kPng.end(), b.begin())) return png_header(b);
  if (b.size() >= 3 && b[0] == 'P' && b[1] == '5') return pgm_header(b);
  if (b.size() >= 3 && b[0] == 0xFF && b[1] == 0xD8 && b[2] == 0xFF) return jpeg_header(b);
  return std::string("a PNG, PGM (P5) or JPEG image, got an unknown format");
}

Expected<ImageHeader, std::string> read_image_header(const std::filesystem::path& file) {
  auto bytes = read_file(file, header_read_limit);
  if (!bytes) return bytes.error();
  return parse_image_header(bytes.value());
}

Expected<cv::Mat, std::string> read_gray_image(const std::filesystem::path& file, const ImageLimits& limits,
                                               ColorPolicy color) {
  auto bytes = read_file(file, limits.max_file_bytes);
  if (!bytes) return bytes.error();
  auto header = parse_image_header(bytes.value());
  if (!header) return header.error();
  const ImageHeader& h = header.value();
  if (auto why = check_limits(h, limits, color); !why.empty()) return why;
  auto& buf = bytes.value();
  cv::Mat img;
  try {
    img = cv::imdecode(cv::Mat(1, static_cast<int>(buf.size()), CV_8UC1, buf.data()), cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception&) {
    return std::string("a decodable image, got a decoder error");
  }
  if (img.empty()) return std::string("a decodable image, got a damaged or truncated file");
  if (img.cols != h.width || img.rows != h.height || img.type() != CV_8UC1)
    return "a decoded image matching its header " + dims(h.width, h.height) + ", got " + dims(img.cols, img.rows);
  return img;
}

std::string apply_opencv_pixel_limit(char** argv, std::int64_t max_pixels) {
  constexpr const char* var = "OPENCV_IO_MAX_IMAGE_PIXELS";
  if (const char* set = std::getenv(var)) {
    char* end = nullptr;
    const long long v = std::strtoll(set, &end, 10);
    if (end != set && *end == '\0' && v > 0 && v <= max_pixels) return "";  // already in force
  }
  if (setenv(var, std::to_string(max_pixels).c_str(), 1) != 0) return std::string("setenv: ") + std::strerror(errno);
  execv("/proc/self/exe", argv);  // returns only on failure
  return std::string("re-exec with ") + var + " set: " + std::strerror(errno);
}

}  // namespace safe_input
