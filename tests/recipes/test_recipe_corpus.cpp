// The malformed-recipe corpus: every kind of damage is made on a real folder by this test, and
// each must be refused with one message naming the file, the key (and line) and the expectation,
// while the library keeps the recipe it had.
#include <doctest/doctest.h>

#include <cstdlib>
#include <functional>
#include <iostream>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "recipe_fixture.hpp"
#include "recipes/library.hpp"

namespace fs = std::filesystem;
using namespace recipes_test;

namespace {

struct Damage {
  const char* name;
  std::function<void(const fs::path& dir)> apply;
  const char* key;       // expected key in the message ("" = whole file, "*" = any)
  int line;              // expected line (0 = none, -1 = any)
  const char* expected;  // a phrase the message must contain
};

void edit(const fs::path& dir, const std::string& from, const std::string& to) {
  replace_in_file(dir / "recipe.yaml", from, to);
}
void append(const fs::path& dir, const std::string& text) {
  write_text(dir / "recipe.yaml", read_text(dir / "recipe.yaml") + text);
}

// A PNG whose IHDR declares w x h; the rest is a token IDAT. Decoding it would need w*h bytes.
void write_png_declaring(const fs::path& file, std::uint32_t w, std::uint32_t h) {
  std::string b = "\x89PNG\r\n\x1a\n";
  auto be32 = [&](std::uint32_t v) {
    for (int s = 24; s >= 0; s -= 8) b += static_cast<char>((v >> s) & 0xFF);
  };
  be32(13);
  b += "IHDR";
  be32(w);
  be32(h);
  b += std::string("\x08\x00\x00\x00\x00", 5);
  be32(0);  // CRC (never reached: the size is refused first)
  be32(8);
  b += "IDATxxxxxxxx";
  be32(0);
  write_text(file, b);
}

const char* kBillionLaughs =
    "a: &a [\"lol\",\"lol\",\"lol\",\"lol\",\"lol\",\"lol\",\"lol\",\"lol\",\"lol\"]\n"
    "b: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]\n"
    "c: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]\n"
    "d: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]\n"
    "e: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d]\n"
    "f: &f [*e,*e,*e,*e,*e,*e,*e,*e,*e]\n"
    "g: &g [*f,*f,*f,*f,*f,*f,*f,*f,*f]\n"
    "h: &h [*g,*g,*g,*g,*g,*g,*g,*g,*g]\n"
    "i: &i [*h,*h,*h,*h,*h,*h,*h,*h,*h]\n";

std::vector<Damage> corpus() {
  return {
      {"unknown top-level key", [](auto& d) { append(d, "colour: red\n"); }, "colour", 30,
       "a key listed in docs/recipes.md"},
      {"misspelled nested key", [](auto& d) { edit(d, "min_score:", "min_scor:"); },
       "match.min_scor", 7, "did you mean match.min_score?"},
      {"text where a number belongs", [](auto& d) { edit(d, "min_score: 0.8", "min_score: high"); },
       "match.min_score", 7, "a number in [0, 1], got 'high'"},
      {"quoted number", [](auto& d) { edit(d, "min_score: 0.8", "min_score: \"0.8\""); },
       "match.min_score", 7, "got the quoted string"},
      {"fraction where an integer belongs", [](auto& d) { edit(d, "number: 2", "number: 2.5"); },
       "number", 3, "an integer in [1, 65535]"},
      {"number above its range", [](auto& d) { edit(d, "min_score: 0.8", "min_score: 1.5"); },
       "match.min_score", 7, "a number in [0, 1], got '1.5'"},
      {"integer above its range", [](auto& d) { edit(d, "number: 2", "number: 70000"); }, "number",
       3, "an integer in [1, 65535], got '70000'"},
      {"hex integer", [](auto& d) { edit(d, "pyramid_levels: 0", "pyramid_levels: 0x3"); },
       "match.pyramid_levels", 12, "an integer in [0, 6]"},
      {"unknown method", [](auto& d) { edit(d, "method: ncc", "method: sad"); }, "match.method", 6,
       "one of l1,l2,ncc, got 'sad'"},
      {"yes for a boolean", [](auto& d) { edit(d, "  defect: true", "  defect: yes"); },
       "reasons.defect", 23, "true or false, got 'yes'"},
      {"missing required key", [](auto& d) { edit(d, "  x_mm: 20\n", ""); }, "size.x_mm", 0,
       "(required)"},
      {"empty value", [](auto& d) { edit(d, "x_mm: 20", "x_mm:"); }, "size.x_mm", 14,
       "a number in [0.5, 1000], got nothing"},
      {".nan", [](auto& d) { edit(d, "min_score: 0.8", "min_score: .nan"); }, "match.min_score", 7,
       "a number in [0, 1], got '.nan'"},
      {".inf", [](auto& d) { edit(d, "x_mm: 20", "x_mm: .inf"); }, "size.x_mm", 14,
       "a number in [0.5, 1000], got '.inf'"},
      {"overflowing number", [](auto& d) { edit(d, "x_mm: 20", "x_mm: 1e400"); }, "size.x_mm", 14,
       "a number in [0.5, 1000]"},
      {"duplicate key", [](auto& d) { append(d, "number: 3\n"); }, "number", 30,
       "each key once (first given at line 3)"},
      {"billion laughs (anchors and aliases)", [](auto& d) { write_text(d / "recipe.yaml", kBillionLaughs); },
       "a", 1, "no anchors or aliases"},
      {"alias alone", [](auto& d) { edit(d, "y_mm: 16", "y_mm: *x"); }, "size.y_mm", 15,
       "no anchors or aliases"},
      {"deep nesting", [](auto& d) { append(d, "deep: {a: {b: {c: {d: {e: 1}}}}}\n"); },
       "deep.a.b.c", 30, "at most 4 levels of nesting"},
      {"a 1 GB file", [](auto& d) { fs::resize_file(d / "recipe.yaml", 1ull << 30); }, "", 0,
       "a file of at most 65536 bytes, got 1073741824 bytes"},
      {"YAML syntax error", [](auto& d) { edit(d, "method: ncc", "method: [ncc"); }, "*", -1,
       "well-formed YAML"},
      {"two documents", [](auto& d) { append(d, "---\nname: other\n"); }, "", 30,
       "a single YAML document"},
      {"top level is a sequence", [](auto& d) { write_text(d / "recipe.yaml", "- a\n- b\n"); }, "", 1,
       "a YAML mapping of keys at the top level"},
      {"empty file", [](auto& d) { write_text(d / "recipe.yaml", ""); }, "", 0,
       "a YAML mapping of keys, got an empty file"},
      {"binary file (NUL bytes)", [](auto& d) { write_text(d / "recipe.yaml", std::string("a: 1\0\0", 6)); },
       "", 0, "text (UTF-8)"},
      {"invalid UTF-8", [](auto& d) { edit(d, "test part", "test \xff\xfe part"); }, "*", -1,
       "well-formed YAML (UTF-8 text)"},
      {"YAML tag", [](auto& d) { edit(d, "min_score: 0.8", "min_score: !!binary 0.8"); },
       "match.min_score", 7, "no YAML tags"},
      {"over-long value", [](auto& d) { edit(d, "test part", std::string(2000, 'x')); },
       "description", 4, "a value of at most 1024 bytes"},
      {"group given as a value", [](auto& d) {
         edit(d, "size:\n  x_mm: 20\n  y_mm: 16\n  tolerance_mm: 1\n", "size: 20\n");
       }, "size", 13, "a mapping with keys x_mm, y_mm, tolerance_mm"},
      {"mapping where a number belongs", [](auto& d) { edit(d, "min_score: 0.8", "min_score: {a: 1}"); },
       "match.min_score", 7, "a number in [0, 1], got a mapping"},
      {"schema version from the future", [](auto& d) { edit(d, "schema_version: 1", "schema_version: 2"); },
       "schema_version", 1, "an integer in [1, 1], got '2'"},
      {"name differs from the folder", [](auto& d) { edit(d, "name: bad", "name: other"); }, "name",
       2, "the recipe folder's name 'bad'"},
      {"name with forbidden characters", [](auto& d) { edit(d, "name: bad", "name: \"../Bad Name\""); },
       "name", 2, "a-z 0-9 _ -"},
      {"angle range reversed", [](auto& d) { edit(d, "angle_min_deg: -180", "angle_min_deg: 90"); edit(d, "angle_max_deg: 180", "angle_max_deg: 10"); },
       "match.angle_max_deg", 9, "a value >= match.angle_min_deg"},
      {"scale range reversed", [](auto& d) { edit(d, "scale_min: 1", "scale_min: 1.2"); },
       "match.scale_max", 11, "a value >= match.scale_min"},
      {"recipe.yaml missing", [](auto& d) { fs::remove(d / "recipe.yaml"); }, "", 0,
       "an existing file"},
      {"recipe.yaml is a directory", [](auto& d) { fs::remove(d / "recipe.yaml"); fs::create_directory(d / "recipe.yaml"); },
       "", 0, "a regular file"},
      {"template image missing", [](auto& d) { fs::remove(d / "template.png"); }, "template.image", 27,
       "an existing image file"},
      {"template image path is a folder", [](auto& d) { fs::create_directory(d / "sub"); edit(d, "image: template.png", "image: sub"); },
       "template.image", 27, "a regular image file"},
      {"unreadable image (not an image)", [](auto& d) { write_text(d / "template.png", "hello, not a picture"); },
       "template.image", 27, "a PNG, PGM (P5) or JPEG image"},
      {"truncated PNG", [](auto& d) {
         const std::string png = read_text(d / "template.png");
         write_text(d / "template.png", png.substr(0, png.size() / 2));
       }, "template.image", 27, "a decodable image"},
      {"PNG declaring 30000x30000 pixels", [](auto& d) { write_png_declaring(d / "template.png", 30000, 30000); },
       "template.image", 27, "an image of at most 2048x2048 and 4194304 pixels, got 30000x30000"},
      {"colour template", [](auto& d) {
         cv::Mat c;
         cv::cvtColor(sample_template(), c, cv::COLOR_GRAY2BGR);
         REQUIRE(cv::imwrite((d / "template.png").string(), c));
       }, "template.image", 27, "a single-channel (gray) image, got 3 channels"},
      {"16-bit template", [](auto& d) {
         cv::Mat w;
         sample_template().convertTo(w, CV_16U, 256);
         REQUIRE(cv::imwrite((d / "template.png").string(), w));
       }, "template.image", 27, "an 8-bit image, got 16-bit"},
      {"JPEG template", [](auto& d) { REQUIRE(cv::imwrite((d / "t.jpg").string(), sample_template())); edit(d, "image: template.png", "image: t.jpg"); },
       "template.image", 27, "a PNG or PGM (lossless) image"},
      {"template too small", [](auto& d) { REQUIRE(cv::imwrite((d / "template.png").string(), cv::Mat(4, 4, CV_8UC1, cv::Scalar(9)))); },
       "template.image", 27, "at least 8x8 pixels"},
      {"path leaving the folder", [](auto& d) { edit(d, "image: template.png", "image: ../../template.png"); },
       "template.image", 27, "leaves the recipe folder"},
      {"absolute path", [](auto& d) { edit(d, "image: template.png", "image: /etc/hostname"); },
       "template.image", 27, "an absolute path"},
      {"symlink leaving the folder", [](auto& d) {
         fs::rename(d / "template.png", d.parent_path() / "outside.png");
         fs::create_symlink(d.parent_path() / "outside.png", d / "template.png");
       }, "template.image", 27, "leaves the recipe folder"},
      {"mask of another size", [](auto& d) { REQUIRE(cv::imwrite((d / "mask.png").string(), cv::Mat(10, 10, CV_8UC1, cv::Scalar(255)))); },
       "template.mask", 28, "the template image's size 64x48, got 10x10"},
      {"all-black mask", [](auto& d) { REQUIRE(cv::imwrite((d / "mask.png").string(), cv::Mat(48, 64, CV_8UC1, cv::Scalar(0)))); },
       "template.mask", 28, "a mask with some part pixels"},
  };
}

}  // namespace

TEST_CASE("every_malformed_recipe_is_refused_naming_file_key_line_and_expectation") {
  const std::vector<Damage> cases = corpus();
  CHECK(cases.size() >= 25);
  const bool print = std::getenv("CELL_PRINT_RECIPE_ERRORS") != nullptr;
  for (const Damage& c : cases) {
    const std::string name = c.name;
    CAPTURE(name);
    TempDir tmp;
    const fs::path good = write_valid_recipe(tmp.path(), "good", 1);
    const fs::path bad = write_valid_recipe(tmp.path(), "bad", 2);
    recipes::RecipeLibrary lib(tmp.path());
    REQUIRE_FALSE(lib.select_by_name("good").has_value());
    REQUIRE(recipes::load_recipe(bad));  // the fixture itself is valid before the damage
    c.apply(bad);

    const auto result = recipes::load_recipe(bad);
    REQUIRE_FALSE(result.has_value());
    const recipes::RecipeError& e = result.error();
    const std::string msg = e.message();
    if (print) std::cout << c.name << "\n    " << msg << "\n";
    CAPTURE(msg);
    CHECK(e.file == bad / "recipe.yaml");
    CHECK(msg.find((bad / "recipe.yaml").string()) == 0);
    const bool any_key = std::string(c.key) == "*";
    if (!any_key) CHECK(e.key == c.key);
    if (c.line >= 0) CHECK(e.line == c.line);
    if (c.line > 0) CHECK(msg.find("recipe.yaml:" + std::to_string(c.line) + ": ") != std::string::npos);
    if (*c.key != '\0' && !any_key) CHECK(msg.find(std::string(": ") + c.key + ": expected ") != std::string::npos);
    CHECK(msg.find(c.expected) != std::string::npos);

    // The cell keeps running the recipe it had.
    const auto err = lib.select_by_name("bad");
    REQUIRE(err.has_value());
    CHECK(err->message() == msg);
    REQUIRE(lib.current() != nullptr);
    CHECK(lib.current()->name == "good");
    CHECK(lib.current()->number == 1);
    CHECK(lib.current()->template_image.size() == cv::Size(64, 48));
  }
}
