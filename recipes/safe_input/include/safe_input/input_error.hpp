#pragma once
// One start-up configuration error: the file, the key (and line), what was expected and what was
// found. Recipes and calibration files report their errors in this one form.
#include <filesystem>
#include <string>

namespace safe_input {

struct InputError {
  std::filesystem::path file;  // the file at fault
  std::string key;             // dotted key ("match.min_score"), "" for the whole file
  int line = 0;                // 1-based line, 0 when not at one line
  std::string expected;
  std::string got;
  // "FILE:LINE: KEY: expected EXPECTED, got GOT"
  std::string message() const;
};

}  // namespace safe_input
