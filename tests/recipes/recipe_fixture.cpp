#include "recipe_fixture.hpp"

#include <doctest/doctest.h>
#include <unistd.h>

#include <atomic>
#include <fstream>
#include <sstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace recipes_test {

namespace fs = std::filesystem;

TempDir::TempDir() {
  static std::atomic<int> counter{0};
  path_ = fs::temp_directory_path() /
          ("cell-recipes-test-" + std::to_string(getpid()) + "-" + std::to_string(counter++));
  fs::remove_all(path_);
  fs::create_directories(path_);
}

TempDir::~TempDir() {
  std::error_code ec;
  fs::remove_all(path_, ec);
}

std::string valid_yaml(const std::string& name, int number) {
  return "schema_version: 1\n"
         "name: " + name + "\n"
         "number: " + std::to_string(number) + "\n"
         "description: \"test part\"\n"
         "match:\n"
         "  method: ncc\n"
         "  min_score: 0.8\n"
         "  angle_min_deg: -180\n"
         "  angle_max_deg: 180\n"
         "  scale_min: 1\n"
         "  scale_max: 1\n"
         "  pyramid_levels: 0\n"
         "size:\n"
         "  x_mm: 20\n"
         "  y_mm: 16\n"
         "  tolerance_mm: 1\n"
         "defect:\n"
         "  threshold: 40\n"
         "  min_area_mm2: 2\n"
         "reasons:\n"
         "  no_match: true\n"
         "  low_score: true\n"
         "  defect: true\n"
         "  size: true\n"
         "max_parts_in_view: 4\n"
         "template:\n"
         "  image: template.png\n"
         "  mask: mask.png\n"
         "  px_per_mm: 3\n";
}

cv::Mat sample_template() {
  cv::Mat t(48, 64, CV_8UC1, cv::Scalar(30));
  cv::ellipse(t, {32, 24}, {28, 20}, 0, 0, 360, cv::Scalar(200), -1, cv::LINE_AA);
  cv::circle(t, {32, 24}, 8, cv::Scalar(60), -1, cv::LINE_AA);
  return t;
}

cv::Mat sample_mask() {
  cv::Mat m(48, 64, CV_8UC1, cv::Scalar(0));
  cv::ellipse(m, {32, 24}, {29, 21}, 0, 0, 360, cv::Scalar(255), -1);
  return m;
}

fs::path write_valid_recipe(const fs::path& root, const std::string& name, int number) {
  const fs::path dir = root / name;
  fs::create_directories(dir);
  write_text(dir / "recipe.yaml", valid_yaml(name, number));
  REQUIRE(cv::imwrite((dir / "template.png").string(), sample_template()));
  REQUIRE(cv::imwrite((dir / "mask.png").string(), sample_mask()));
  return dir;
}

void write_text(const fs::path& file, const std::string& text) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out << text;
  REQUIRE(out.good());
}

std::string read_text(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void replace_in_file(const fs::path& file, const std::string& from, const std::string& to) {
  std::string text = read_text(file);
  const auto pos = text.find(from);
  REQUIRE_MESSAGE(pos != std::string::npos, "fixture text not found: " << from);
  text.replace(pos, from.size(), to);
  write_text(file, text);
}

}  // namespace recipes_test
