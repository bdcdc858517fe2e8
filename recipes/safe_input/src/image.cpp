#include "safe_input/image.hpp"

#include <array>
#include <cctype>
#include <fstream>
#include <system_error>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace safe_input {
namespace {

using Bytes = std::vector<unsigned char>;
using HeaderResult = Expected<ImageHeader, std::string>;

Bytes read_prefix(const std::filesystem::path& file, std::size_t n) {
  std::ifstream in(file, std::ios::binary);
  Bytes b(n);
  in.read(reinterpret_cast<char*>(b.data()), static_cast<std::streamsize>(n));
  b.resize(static_cast<std::size_t>(in.gcount()));
  return b;
}

std::uint32_t be32(const Bytes& b, std::size_t at) {
  return (std::uint32_t{b[at]} << 24) | (std::uint32_t{b[at + 1]} << 16) |
         (std::uint32_t{b[at + 2]} << 8) | std::uint32_t{b[at + 3]};
}
int be16(const Bytes& b, std::size_t at) { return (b[at] << 8) | b[at + 1]; }

// PNG: 8-byte signature, then the IHDR chunk must come first (PNG spec 5.2, 11.2.2).
HeaderResult png_header(const Bytes& b) {
  if (b.size() < 26 || b[12] != 'I' || b[13] != 'H' || b[14] != 'D' || b[15] != 'R')
    return std::string("a PNG with an IHDR chunk first, got a damaged header");
  const std::uint32_t w = be32(b, 16), h = be32(b, 20);
  if (w == 0 || h == 0 || w > 0x7fffffffu || h > 0x7fffffffu)
    return std::string("a PNG with a valid size, got " + std::to_string(w) + "x" +
                       std::to_string(h));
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

// Netpbm P5: "P5" whitespace width whitespace height whitespace maxval, '#' comments allowed.
HeaderResult pgm_header(const Bytes& b) {
  std::size_t i = 2;
  std::array<long long, 3> v{};
  for (auto& out : v) {
    while (i < b.size() && (std::isspace(b[i]) || b[i] == '#')) {
      if (b[i] == '#')
        while (i < b.size() && b[i] != '\n') ++i;
      else
        ++i;
    }
    if (i >= b.size() || !std::isdigit(b[i])) return std::string("a PGM with a valid header");
    long long n = 0;
    while (i < b.size() && std::isdigit(b[i]) && n < 1'000'000'000) n = n * 10 + (b[i++] - '0');
    out = n;
  }
  if (v[0] <= 0 || v[1] <= 0 || v[0] > 0x7fffffff || v[1] > 0x7fffffff || v[2] <= 0 ||
      v[2] > 65535)
    return std::string("a PGM with a valid size and maxval");
  return ImageHeader{"pgm", static_cast<int>(v[0]), static_cast<int>(v[1]), v[2] > 255 ? 16 : 8, 1};
}

// JPEG: walk the marker segments to the first start-of-frame (ITU T.81 B.2.2).
HeaderResult jpeg_header(const std::filesystem::path& file) {
  const Bytes b = read_prefix(file, 256 * 1024);
  std::size_t i = 2;
  while (i + 9 < b.size()) {
    if (b[i] != 0xFF) return std::string("a JPEG with valid markers");
    const int marker = b[i + 1];
    if (marker == 0xFF) { ++i; continue; }
    const int len = be16(b, i + 2);
    const bool sof = marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 &&
                     marker != 0xCC;
    if (sof) {
      const int h = be16(b, i + 5), w = be16(b, i + 7);
      if (w == 0 || h == 0) return std::string("a JPEG with a valid size");
      return ImageHeader{"jpeg", w, h, b[i + 4], b[i + 9]};
    }
    if (len < 2) return std::string("a JPEG with valid markers");
    i += 2 + static_cast<std::size_t>(len);
  }
  return std::string("a JPEG with a frame header in its first 256 KiB");
}

std::string dims(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }

}  // namespace

Expected<ImageHeader, std::string> read_image_header(const std::filesystem::path& file) {
  const Bytes b = read_prefix(file, 64);
  static constexpr std::array<unsigned char, 8> kPng{0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  if (b.size() >= 8 && std::equal(kPng.begin(), kPng.end(), b.begin())) return png_header(b);
  if (b.size() >= 3 && b[0] == 'P' && b[1] == '5') return pgm_header(read_prefix(file, 4096));
  if (b.size() >= 3 && b[0] == 0xFF && b[1] == 0xD8 && b[2] == 0xFF) return jpeg_header(file);
  return std::string("a PNG, PGM (P5) or JPEG image, got an unknown format");
}

Expected<cv::Mat, std::string> read_gray_image(const std::filesystem::path& file,
                                               const ImageLimits& limits, ColorPolicy color) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec))
    return std::string(std::filesystem::exists(file, ec) ? "a regular image file, got a directory "
                                                           "or special file"
                                                         : "an existing image file, got none");
  const auto bytes = std::filesystem::file_size(file, ec);
  if (ec || bytes > limits.max_file_bytes)
    return "an image file of at most " + std::to_string(limits.max_file_bytes) + " bytes, got " +
           (ec ? ec.message() : std::to_string(bytes) + " bytes");
  auto header = read_image_header(file);
  if (!header) return header.error();
  const ImageHeader& h = header.value();
  const bool too_big = h.width > limits.max_side_px || h.height > limits.max_side_px ||
                       std::int64_t{h.width} * h.height > limits.max_pixels;
  if (too_big)
    return "an image of at most " + dims(limits.max_side_px, limits.max_side_px) + " and " +
           std::to_string(limits.max_pixels) + " pixels, got " + dims(h.width, h.height);
  if (h.bit_depth != 8) return "an 8-bit image, got " + std::to_string(h.bit_depth) + "-bit";
  if (color == ColorPolicy::require_gray && h.channels != 1)
    return "a single-channel (gray) image, got " + std::to_string(h.channels) + " channels";
  cv::Mat img;
  try {
    img = cv::imread(file.string(), cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception&) {
    return std::string("a decodable image, got a decoder error");
  }
  if (img.empty()) return std::string("a decodable image, got a damaged or truncated file");
  if (img.cols != h.width || img.rows != h.height || img.type() != CV_8UC1)
    return "a decoded image matching its header " + dims(h.width, h.height) + ", got " +
           dims(img.cols, img.rows);
  return img;
}

}  // namespace safe_input
