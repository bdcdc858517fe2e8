#pragma once
// Builds real recipe folders on disk for the tests: a valid one, which a test then damages.
#include <filesystem>
#include <string>

#include <opencv2/core.hpp>

namespace recipes_test {

// A fresh, empty, unique folder under the system temp dir, removed by the destructor.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

// The recipe.yaml text of a valid recipe named `name` with product number `number`.
std::string valid_yaml(const std::string& name, int number);

// A 64x48 textured gray template and its elliptical mask.
cv::Mat sample_template();
cv::Mat sample_mask();

// Writes a valid recipe folder root/name (recipe.yaml, template.png, mask.png); returns it.
std::filesystem::path write_valid_recipe(const std::filesystem::path& root, const std::string& name,
                                         int number);

void write_text(const std::filesystem::path& file, const std::string& text);
std::string read_text(const std::filesystem::path& file);
// Replaces the first `from` in the file by `to`; fails the test if `from` is absent.
void replace_in_file(const std::filesystem::path& file, const std::string& from,
                     const std::string& to);

}  // namespace recipes_test
