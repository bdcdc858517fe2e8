#include "recipes/load.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <optional>
#include <sstream>
#include <system_error>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "recipes/schema.hpp"
#include "safe_input/image.hpp"
#include "safe_input/yaml.hpp"

namespace recipes {
namespace {

namespace fs = std::filesystem;
using safe_input::Entry;
using safe_input::Kind;

std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0u : 1u)});
      diag = up;
    }
  }
  return row[b.size()];
}

bool is_group(std::string_view key) {
  for (const KeySpec& k : recipe_keys()) {
    std::string_view s = k.key;
    if (s.size() > key.size() && s.substr(0, key.size()) == key && s[key.size()] == '.')
      return true;
  }
  return false;
}

std::string unknown_key_expectation(const std::string& key) {
  const KeySpec* best = nullptr;
  std::size_t best_d = 99;
  for (const KeySpec& k : recipe_keys()) {
    const std::size_t d = edit_distance(key, k.key);
    if (d < best_d) best_d = d, best = &k;
  }
  std::string s = "a key listed in docs/recipes.md";
  if (best != nullptr && best_d <= 3) s += " (did you mean " + std::string(best->key) + "?)";
  return s;
}

std::string group_expectation(const std::string& group) {
  std::string s = "a mapping with keys";
  const char* sep = " ";
  for (const KeySpec& k : recipe_keys()) {
    std::string_view name = k.key;
    if (name.substr(0, group.size() + 1) == group + ".") {
      s += sep + std::string(name.substr(group.size() + 1));
      sep = ", ";
    }
  }
  return s;
}

bool valid_name(const std::string& s) {
  if (s.empty() || !(std::isalnum(static_cast<unsigned char>(s[0])) != 0)) return false;
  return std::all_of(s.begin(), s.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '-';
  });
}

// Type check, then range check. nullopt = fine, with `out` filled.
std::optional<std::string> convert(const KeySpec& k, const Entry& e, KeyValue& out) {
  switch (k.type) {
    case KeyType::integer: {
      auto v = safe_input::to_int(e);
      if (!v || static_cast<double>(*v) < k.min || static_cast<double>(*v) > k.max)
        return safe_input::describe(e);
      out.i = *v;
      return std::nullopt;
    }
    case KeyType::number: {
      auto v = safe_input::to_double(e);
      if (!v || *v < k.min || *v > k.max) return safe_input::describe(e);
      out.d = *v;
      return std::nullopt;
    }
    case KeyType::boolean: {
      auto v = safe_input::to_bool(e);
      if (!v) return safe_input::describe(e);
      out.b = *v;
      return std::nullopt;
    }
    case KeyType::text:
    case KeyType::choice:
    case KeyType::file: break;
  }
  if (e.kind != Kind::scalar) return safe_input::describe(e);
  out.s = e.text;
  if (k.type == KeyType::choice) {
    std::string c = std::string("|") + k.choices + "|";
    if (e.text.empty() || c.find("|" + e.text + "|") == std::string::npos)
      return safe_input::describe(e);
  }
  if (k.type == KeyType::text) {
    const double n = static_cast<double>(e.text.size());
    const bool bad_name = std::string_view(k.key) == "name" && !valid_name(e.text);
    if (n < k.min || n > k.max || bad_name) return safe_input::describe(e);
  }
  return std::nullopt;
}

// The image path must stay inside the recipe folder, symlinks included.
std::optional<std::string> resolve_inside(const fs::path& folder, const std::string& rel,
                                          fs::path& out) {
  const fs::path p(rel);
  if (p.is_absolute()) return "'" + rel + "' (an absolute path)";
  std::error_code ec;
  const fs::path base = fs::weakly_canonical(folder, ec);
  if (ec) return "'" + rel + "' (folder not resolvable: " + ec.message() + ")";
  const fs::path full = fs::weakly_canonical(folder / p, ec);
  if (ec) return "'" + rel + "' (not resolvable: " + ec.message() + ")";
  auto [b, f] = std::mismatch(base.begin(), base.end(), full.begin(), full.end());
  if (b != base.end() || f == full.end()) return "'" + rel + "' (leaves the recipe folder)";
  out = full;
  return std::nullopt;
}

class Loader {
 public:
  explicit Loader(fs::path folder) : folder_(std::move(folder)), file_(folder_ / "recipe.yaml") {}

  RecipeResult run() {
    safe_input::Limits limits;
    limits.max_file_bytes = kMaxRecipeFileBytes;
    limits.max_depth = kMaxRecipeNesting;
    auto parsed = safe_input::parse_file(file_, limits);
    if (auto* e = std::get_if<safe_input::Error>(&parsed))
      return RecipeError{file_, e->key, e->line, e->expected, e->got};
    const auto& doc = std::get<safe_input::Document>(parsed);
    Recipe r;
    r.folder = folder_;
    std::vector<const KeySpec*> given;
    for (const Entry& e : doc.entries)
      if (auto err = apply(e, r, given)) return *err;
    if (auto err = check_required(doc, given)) return *err;
    if (auto err = check_consistency(doc, r)) return *err;
    if (auto err = load_images(doc, r)) return *err;
    return r;
  }

 private:
  std::optional<RecipeError> apply(const Entry& e, Recipe& r, std::vector<const KeySpec*>& given) {
    const KeySpec* k = find_key(e.key);
    if (k == nullptr) {
      if (is_group(e.key)) {
        if (e.kind == Kind::mapping) return std::nullopt;
        return error(e, group_expectation(e.key), safe_input::describe(e));
      }
      return error(e, unknown_key_expectation(e.key), "an unknown key");
    }
    KeyValue v;
    if (auto got = convert(*k, e, v)) return error(e, expectation(*k), *got);
    k->apply(r, v);
    given.push_back(k);
    return std::nullopt;
  }

  std::optional<RecipeError> check_required(const safe_input::Document& doc,
                                            const std::vector<const KeySpec*>& given) const {
    (void)doc;
    for (const KeySpec& k : recipe_keys()) {
      if (k.default_text != nullptr) continue;
      if (std::find(given.begin(), given.end(), &k) == given.end())
        return RecipeError{file_, k.key, 0, expectation(k) + " (required)", "nothing"};
    }
    return std::nullopt;
  }

  std::optional<RecipeError> check_consistency(const safe_input::Document& doc,
                                               const Recipe& r) const {
    std::error_code ec;
    const std::string folder_name = fs::weakly_canonical(folder_, ec).filename().string();
    if (r.name != folder_name)
      return at(doc, "name", "the recipe folder's name '" + folder_name + "'", "'" + r.name + "'");
    if (r.angle_min_deg > r.angle_max_deg)
      return at(doc, "match.angle_max_deg", "a value >= match.angle_min_deg", "a smaller one");
    if (r.scale_min > r.scale_max)
      return at(doc, "match.scale_max", "a value >= match.scale_min", "a smaller one");
    if (r.light.gain_min > r.light.gain_max)
      return at(doc, "light.gain_max", "a value >= light.gain_min", "a smaller one");
    return std::nullopt;
  }

  std::optional<RecipeError> load_images(const safe_input::Document& doc, Recipe& r) {
    safe_input::ImageLimits lim;
    lim.max_file_bytes = kMaxTemplateFileBytes;
    lim.max_side_px = kMaxTemplateSidePx;
    lim.max_pixels = kMaxTemplatePixels;
    lim.lossless_only = true;  // refused from the header, before any decoding
    if (auto err = load_one(doc, "template.image", r.template_image_file, lim, r.template_image))
      return err;
    if (r.template_image.cols < kMinTemplateSidePx || r.template_image.rows < kMinTemplateSidePx)
      return at(doc, "template.image",
                "an image of at least " + std::to_string(kMinTemplateSidePx) + "x" +
                    std::to_string(kMinTemplateSidePx) + " pixels",
                std::to_string(r.template_image.cols) + "x" + std::to_string(r.template_image.rows));
    if (auto err = check_origin(doc, r)) return err;
    if (auto err = load_belt(doc, lim, r)) return err;
    if (r.template_mask_file.empty()) return std::nullopt;
    cv::Mat mask;
    if (auto err = load_one(doc, "template.mask", r.template_mask_file, lim, mask)) return err;
    if (mask.size() != r.template_image.size())
      return at(doc, "template.mask",
                "the template image's size " + std::to_string(r.template_image.cols) + "x" +
                    std::to_string(r.template_image.rows),
                std::to_string(mask.cols) + "x" + std::to_string(mask.rows));
    cv::threshold(mask, r.template_mask, 127, 255, cv::THRESH_BINARY);
    if (cv::countNonZero(r.template_mask) == 0)
      return at(doc, "template.mask", "a mask with some part pixels (>= 128)", "an all-black mask");
    return std::nullopt;
  }

  // The belt mask, to 255 (hole), 128 (belt around the part) and 0; holes need belt to compare with.
  std::optional<RecipeError> load_belt(const safe_input::Document& doc, const safe_input::ImageLimits& lim, Recipe& r) {
    if (r.template_belt_file.empty()) return std::nullopt;
    cv::Mat belt;
    if (auto err = load_one(doc, "template.belt", r.template_belt_file, lim, belt)) return err;
    if (belt.size() != r.template_image.size())
      return at(doc, "template.belt",
                "the template image's size " + std::to_string(r.template_image.cols) + "x" +
                    std::to_string(r.template_image.rows),
                std::to_string(belt.cols) + "x" + std::to_string(belt.rows));
    const cv::Mat hole = belt >= 192, around = (belt >= 64) & (belt < 192);
    if (cv::countNonZero(hole) > 0 && cv::countNonZero(around) == 0)
      return at(doc, "template.belt", "belt around the part (64..191) to compare its holes (>= 192) with",
                "holes only");
    r.template_belt = cv::Mat::zeros(belt.size(), CV_8UC1);
    r.template_belt.setTo(128, around);
    r.template_belt.setTo(255, hole);
    return std::nullopt;
  }

  // The part's point must lie on the template (within half its size of its centre).
  std::optional<RecipeError> check_origin(const safe_input::Document& doc, const Recipe& r) const {
    const bool x_out = std::abs(r.origin_x_px) > r.template_image.cols / 2.0;
    if (!x_out && std::abs(r.origin_y_px) <= r.template_image.rows / 2.0) return std::nullopt;
    std::ostringstream want, got;
    want << "a point inside the " << r.template_image.cols << "x" << r.template_image.rows
         << " template (within half its size of its centre)";
    got << "(" << r.origin_x_px << ", " << r.origin_y_px << ")";
    return at(doc, x_out ? "template.origin_x_px" : "template.origin_y_px", want.str(), got.str());
  }

  std::optional<RecipeError> load_one(const safe_input::Document& doc, const char* key,
                                      fs::path& file, const safe_input::ImageLimits& lim,
                                      cv::Mat& out) {
    fs::path full;
    if (auto bad = resolve_inside(folder_, file.string(), full))
      return at(doc, key, "a relative path to a file inside the recipe folder", *bad);
    auto img = safe_input::read_gray_image(full, lim, safe_input::ColorPolicy::require_gray);
    if (!img) {
      // read_gray_image says "WHAT, got WHAT"; split it into the two halves of our message.
      const std::string& why = img.error();
      const auto pos = why.find(", got ");
      const std::string got = pos == std::string::npos ? "a bad image" : why.substr(pos + 6);
      return at(doc, key, why.substr(0, pos), got + " (" + full.string() + ")");
    }
    file = full;
    out = img.value();
    return std::nullopt;
  }

  RecipeError at(const safe_input::Document& doc, const std::string& key, std::string expected,
                 std::string got) const {
    const Entry* e = doc.find(key);
    return RecipeError{file_, key, e != nullptr ? e->line : 0, std::move(expected), std::move(got)};
  }
  RecipeError error(const Entry& e, std::string expected, std::string got) const {
    return RecipeError{file_, e.key, e.line, std::move(expected), std::move(got)};
  }

  fs::path folder_;
  fs::path file_;
};

}  // namespace


RecipeResult load_recipe(const std::filesystem::path& folder) {
  try {
    return Loader(folder).run();
  } catch (const std::exception& e) {
    return RecipeError{folder / "recipe.yaml", "", 0, "a loadable recipe", e.what()};
  } catch (...) {
    return RecipeError{folder / "recipe.yaml", "", 0, "a loadable recipe", "an unknown failure"};
  }
}

RecipeResult check_recipe_path(const std::filesystem::path& path) {
  std::error_code ec;
  if (std::filesystem::is_regular_file(path, ec)) return load_recipe(path.parent_path());
  return load_recipe(path);
}

}  // namespace recipes
