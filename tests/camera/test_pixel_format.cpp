// Pixel format conversion against a reference written here from the formats' definitions: random
// pixel values are packed byte by byte the way the GigE Vision / PFNC texts describe, converted,
// and every output pixel must be the value's 8 most significant bits. Bayer mosaics are made from
// colour images and must come out as their gray.
#include <doctest/doctest.h>

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "cell/camera/pixel_format.hpp"
#include "pixel_packing.hpp"

using namespace cell::camera;
using cell::camera::testing::pack_row;


TEST_CASE("every_mono_format_keeps_the_8_most_significant_bits_of_each_pixel") {
  std::mt19937 rng(12);
  int checked_formats = 0;
  for (const PixelFormat& f : supported_pixel_formats()) {
    if (f.bayer != BayerPattern::none) continue;
    ++checked_formats;
    for (int trial = 0; trial < 20; ++trial) {
      const int width = std::uniform_int_distribution<int>(1, 41)(rng);
      const int height = std::uniform_int_distribution<int>(1, 9)(rng);
      const int padding = std::uniform_int_distribution<int>(0, 5)(rng);
      CAPTURE(f.name);
      CAPTURE(width);
      CAPTURE(height);
      CAPTURE(padding);
      const std::size_t stride = row_bytes(f, width) + static_cast<std::size_t>(padding);
      std::vector<std::uint8_t> buffer(stride * static_cast<std::size_t>(height), 0);
      std::vector<std::vector<unsigned>> values(static_cast<std::size_t>(height));
      std::uniform_int_distribution<unsigned> value(0, (1u << f.bits) - 1u);
      for (int y = 0; y < height; ++y) {
        for (int x = 0; x < width; ++x) values[y].push_back(value(rng));
        pack_row(f, values[y], buffer.data() + stride * static_cast<std::size_t>(y));
        // Padding bytes hold rubbish on the wire; they must not leak into the image.
        for (int p = 0; p < padding; ++p)
          buffer[stride * static_cast<std::size_t>(y) + row_bytes(f, width) + static_cast<std::size_t>(p)] = 0xA5;
      }
      cv::Mat out;
      std::string why;
      REQUIRE(convert_to_mono8(f, buffer.data(), buffer.size(), width, height, stride, out, why));
      REQUIRE(out.type() == CV_8UC1);
      REQUIRE(out.size() == cv::Size(width, height));
      int wrong = 0;
      for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x)
          wrong += out.at<std::uint8_t>(y, x) != (values[y][x] >> (f.bits - 8));
      CHECK(wrong == 0);
    }
  }
  CHECK(checked_formats == 9);
}

TEST_CASE("a_buffer_too_small_for_its_image_is_refused") {
  const PixelFormat& f = *find_pixel_format("Mono12Packed");
  CHECK(row_bytes(f, 4) == 6);
  CHECK(row_bytes(f, 3) == 5);  // the last pixel alone takes 2 bytes
  std::vector<std::uint8_t> buffer(6 * 3 - 1);
  cv::Mat out;
  std::string why;
  CHECK_FALSE(convert_to_mono8(f, buffer.data(), buffer.size(), 4, 3, 6, out, why));
  CHECK(why == "17 bytes cannot hold a 4x3 Mono12Packed image");
  CHECK_FALSE(convert_to_mono8(f, buffer.data(), buffer.size(), 4, 2, 5, out, why));  // stride < row
}

TEST_CASE("formats_are_found_by_pfnc_code_and_by_name") {
  CHECK(std::string(find_pixel_format(0x01080001u)->name) == "Mono8");
  CHECK(find_pixel_format("Mono12p")->pfnc == 0x010C0047u);
  CHECK(find_pixel_format("BayerRG8")->bayer == BayerPattern::rg);
  CHECK(find_pixel_format(0x02180014u) == nullptr);  // RGB8: colour is not what the cell inspects
  CHECK(find_pixel_format("Mono9") == nullptr);
  // Bits per pixel as the PFNC code carries it (bits 16-23) is what the buffer holds.
  for (const PixelFormat& f : supported_pixel_formats()) {
    CAPTURE(f.name);
    CHECK(row_bytes(f, 8) == ((f.pfnc >> 16) & 0xFF));
  }
}

namespace {

// A smooth colour scene: red, green and blue ramps in different directions.
cv::Mat colour_scene(int width, int height) {
  cv::Mat bgr(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      bgr.at<cv::Vec3b>(y, x) = cv::Vec3b(static_cast<std::uint8_t>(40 + 3 * y),
                                          static_cast<std::uint8_t>(200 - x),
                                          static_cast<std::uint8_t>(20 + 4 * x));
  return bgr;
}

// Samples the scene through the colour filter GenICam names by its first row's two colours.
std::vector<std::uint8_t> mosaic(const cv::Mat& bgr, const std::string& first_row) {
  std::vector<std::uint8_t> raw(bgr.total());
  const std::string second_row = first_row == "RG" ? "GB" : first_row == "GR" ? "BG"
                                 : first_row == "GB" ? "RG" : "GR";
  for (int y = 0; y < bgr.rows; ++y)
    for (int x = 0; x < bgr.cols; ++x) {
      const char colour = (y % 2 == 0 ? first_row : second_row)[static_cast<std::size_t>(x % 2)];
      const int channel = colour == 'B' ? 0 : colour == 'G' ? 1 : 2;
      raw[static_cast<std::size_t>(y * bgr.cols + x)] = bgr.at<cv::Vec3b>(y, x)[channel];
    }
  return raw;
}

double mean_gray_error(const cv::Mat& bgr, const std::string& pattern, const PixelFormat& f) {
  const std::vector<std::uint8_t> raw = mosaic(bgr, pattern);
  cv::Mat out;
  std::string why;
  REQUIRE(convert_to_mono8(f, raw.data(), raw.size(), bgr.cols, bgr.rows,
                           static_cast<std::size_t>(bgr.cols), out, why));
  // ITU-R BT.601 luma of the true colours, away from the border the demosaic guesses at.
  double sum = 0.0;
  int n = 0;
  for (int y = 2; y < bgr.rows - 2; ++y)
    for (int x = 2; x < bgr.cols - 2; ++x) {
      const cv::Vec3b c = bgr.at<cv::Vec3b>(y, x);
      const double luma = 0.299 * c[2] + 0.587 * c[1] + 0.114 * c[0];
      sum += std::abs(luma - out.at<std::uint8_t>(y, x));
      ++n;
    }
  return sum / n;
}

}  // namespace

TEST_CASE("bayer_mosaics_come_out_as_the_gray_of_the_scene_for_each_filter_layout") {
  const cv::Mat scene = colour_scene(48, 40);
  for (const char* pattern : {"RG", "GR", "GB", "BG"}) {
    CAPTURE(pattern);
    const PixelFormat& right = *find_pixel_format(std::string("Bayer") + pattern + "8");
    CHECK(mean_gray_error(scene, pattern, right) < 2.0);
    // The filter read the other way round swaps red and blue: far off, so the test can tell.
    const char* swapped = std::string(pattern) == "RG" ? "BG" : std::string(pattern) == "BG" ? "RG"
                          : std::string(pattern) == "GR" ? "GB" : "GR";
    const PixelFormat& wrong = *find_pixel_format(std::string("Bayer") + swapped + "8");
    CHECK(mean_gray_error(scene, pattern, wrong) > 5.0);
  }
}

TEST_CASE("deep_bayer_formats_are_shifted_to_8_bits_before_the_demosaic") {
  const cv::Mat scene = colour_scene(32, 24);
  const std::vector<std::uint8_t> raw8 = mosaic(scene, "RG");
  // The same mosaic as 12-bit pixels (value * 16 + 9: the low bits must not matter).
  std::vector<std::uint8_t> raw12(raw8.size() * 2);
  for (std::size_t i = 0; i < raw8.size(); ++i) {
    const unsigned v = raw8[i] * 16u + 9u;
    raw12[2 * i] = static_cast<std::uint8_t>(v & 0xFF);
    raw12[2 * i + 1] = static_cast<std::uint8_t>(v >> 8);
  }
  cv::Mat from8, from12;
  std::string why;
  REQUIRE(convert_to_mono8(*find_pixel_format("BayerRG8"), raw8.data(), raw8.size(), 32, 24, 32, from8, why));
  REQUIRE(convert_to_mono8(*find_pixel_format("BayerRG12"), raw12.data(), raw12.size(), 32, 24, 64, from12, why));
  CHECK(cv::norm(from8, from12, cv::NORM_INF) == 0);
}
