#include <doctest/doctest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <variant>

#include <opencv2/imgcodecs.hpp>

#include "safe_input/image.hpp"
#include "safe_input/yaml.hpp"

using safe_input::Document;
using safe_input::Error;

namespace {
Document parse_ok(const char* text) {
  auto r = safe_input::parse_text(text);
  if (auto* e = std::get_if<Error>(&r)) FAIL("unexpected error at " << e->key << ": " << e->expected);
  return std::get<Document>(r);
}
Error parse_err(const char* text, const safe_input::Limits& lim = {}) {
  auto r = safe_input::parse_text(text, lim);
  REQUIRE(std::holds_alternative<Error>(r));
  return std::get<Error>(r);
}
}  // namespace

TEST_CASE("nested_keys_come_out_dotted_with_their_lines") {
  const Document d = parse_ok("a: 1\nb:\n  c: x\n  d: [1, 2, 3]\n");
  REQUIRE(d.find("a") != nullptr);
  CHECK(d.find("a")->text == "1");
  CHECK(d.find("a")->line == 1);
  REQUIRE(d.find("b.c") != nullptr);
  CHECK(d.find("b.c")->line == 3);
  CHECK(d.find("b")->kind == safe_input::Kind::mapping);
  REQUIRE(d.find("b.d") != nullptr);
  CHECK(d.find("b.d")->items == std::vector<std::string>{"1", "2", "3"});
}

TEST_CASE("numbers_are_strict_decimal_literals") {
  safe_input::Entry e;
  auto num = [&](const char* t, bool plain = true) {
    e.text = t;
    e.plain = plain;
    return safe_input::to_double(e);
  };
  CHECK(num("0.25") == doctest::Approx(0.25));
  CHECK(num("-1e-3") == doctest::Approx(-0.001));
  CHECK_FALSE(num(".nan").has_value());
  CHECK_FALSE(num("nan").has_value());
  CHECK_FALSE(num("inf").has_value());
  CHECK_FALSE(num("-.inf").has_value());
  CHECK_FALSE(num("0x10").has_value());
  CHECK_FALSE(num("1e999").has_value());
  CHECK_FALSE(num("1,5").has_value());
  CHECK_FALSE(num("2", false).has_value());  // quoted
  e.plain = true;
  e.text = "12";
  CHECK(safe_input::to_int(e) == 12);
  e.text = "12.0";
  CHECK_FALSE(safe_input::to_int(e).has_value());
  e.text = "yes";
  CHECK_FALSE(safe_input::to_bool(e).has_value());
  e.text = "false";
  CHECK(safe_input::to_bool(e) == false);
}

TEST_CASE("aliases_are_refused_before_any_expansion") {
  const Error e = parse_err("a: &x 1\nb: *x\n");
  CHECK(e.line == 1);
  CHECK(e.expected.find("no anchors") != std::string::npos);
}

TEST_CASE("duplicate_keys_name_both_lines") {
  const Error e = parse_err("a: 1\nb: 2\na: 3\n");
  CHECK(e.key == "a");
  CHECK(e.line == 3);
  CHECK(e.expected.find("line 1") != std::string::npos);
}

TEST_CASE("deep_nesting_is_refused_at_the_stated_depth") {
  safe_input::Limits lim;
  lim.max_depth = 3;
  CHECK(std::holds_alternative<Document>(safe_input::parse_text("a: {b: {c: 1}}\n", lim)));
  const Error e = parse_err("a: {b: {c: {d: 1}}}\n", lim);
  CHECK(e.expected == "at most 3 levels of nesting");
  // A flow sequence nested thousands deep is stopped at the limit, not by running out of stack.
  const std::string deep = "a: " + std::string(5000, '[') + std::string(5000, ']') + "\n";
  CHECK(std::holds_alternative<Error>(safe_input::parse_text(deep)));
}

TEST_CASE("event_count_limit_bounds_work_on_wide_files") {
  safe_input::Limits lim;
  lim.max_events = 50;
  std::string text;
  for (int i = 0; i < 100; ++i) text += "k" + std::to_string(i) + ": 1\n";
  const Error e = parse_err(text.c_str(), lim);
  CHECK(e.expected == "at most 50 YAML nodes");
}

// ---- images: the header walk agrees with the decoders (libjpeg, libpng, OpenCV's PxM) ----

namespace {

using Buffer = std::vector<unsigned char>;

// (push_back: insert() of an initializer list trips GCC 12's -Warray-bounds false positive)
void append(Buffer& b, std::initializer_list<unsigned char> bytes) {
  for (unsigned char x : bytes) b.push_back(x);
}
void append(Buffer& b, const Buffer& more) {
  for (unsigned char x : more) b.push_back(x);
}
Buffer bytes_of(std::initializer_list<unsigned char> bytes) {
  Buffer b;
  append(b, bytes);
  return b;
}

cv::Mat pattern(int w, int h) {
  cv::Mat m(h, w, CV_8UC1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) m.at<unsigned char>(y, x) = static_cast<unsigned char>((x * 7 + y * 13) & 0xFF);
  return m;
}

Buffer encode(const char* ext, const cv::Mat& m) {
  Buffer b;
  REQUIRE(cv::imencode(ext, m, b));
  return b;
}

// The size the header walk finds and the size the library's decoder finds, for the same bytes.
std::pair<cv::Size, cv::Size> both_sizes(const Buffer& b) {
  const auto hd = safe_input::parse_image_header(b);
  const cv::Size ours = hd ? cv::Size(hd->width, hd->height) : cv::Size(-1, -1);
  cv::Mat dec = cv::imdecode(b, cv::IMREAD_UNCHANGED);
  return {ours, dec.empty() ? cv::Size(-1, -1) : dec.size()};
}

struct TempFile {
  std::filesystem::path path;
  explicit TempFile(const std::string& name, const Buffer& bytes)
      : path(std::filesystem::temp_directory_path() / ("cell_safe_input_" + std::to_string(::getpid()) + "_" + name)) {
    std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  }
  ~TempFile() { std::filesystem::remove(path); }
};

}  // namespace

TEST_CASE("jpeg_parameterless_markers_before_the_frame_header_are_walked_as_libjpeg_walks_them") {
  const Buffer plain = encode(".jpg", pattern(37, 23));
  REQUIRE(plain[0] == 0xFF);
  REQUIRE(plain[1] == 0xD8);
  const std::vector<Buffer> inserts = {
      bytes_of({0xFF, 0x01}),                    // TEM
      bytes_of({0xFF, 0xD3}),                    // RST3
      bytes_of({0xFF, 0x01, 0xFF, 0xD0, 0xFF, 0xD7}),
      bytes_of({0xFF, 0xFF, 0xFF, 0x01}),        // fill bytes before a marker
      bytes_of({0xFF, 0xFE, 0x00, 0x05, 'a', 'b', 'c'}),  // a comment segment (with a length)
      bytes_of({0xFF, 0x00, 0x12, 0x34}),        // a stuffed FF 00 and stray bytes: libjpeg skips them
  };
  for (const auto& ins : inserts) {
    Buffer b(plain.begin(), plain.begin() + 2);
    append(b, ins);
    b.insert(b.end(), plain.begin() + 2, plain.end());
    const auto [ours, libjpeg] = both_sizes(b);
    CAPTURE(ins.size());
    CHECK(libjpeg == cv::Size(37, 23));  // libjpeg takes them
    CHECK(ours == libjpeg);              // and so does our walk
  }
}

TEST_CASE("jpeg_headers_libjpeg_refuses_are_refused_too") {
  const Buffer plain = encode(".jpg", pattern(16, 16));
  const Buffer eoi = bytes_of({0xFF, 0xD8, 0xFF, 0xD9});             // end of image before a frame
  const Buffer cut(plain.begin(), plain.begin() + 6);                // a segment length past the end
  const Buffer sos = bytes_of({0xFF, 0xD8, 0xFF, 0xDA, 0x00, 0x02});  // a scan before a frame
  Buffer stray = bytes_of({0xFF, 0xD8, 0x12, 0x34});                  // no FF D8 FF signature
  append(stray, Buffer(plain.begin() + 2, plain.end()));
  for (const auto& b : {eoi, cut, sos, stray}) {
    CHECK_FALSE(safe_input::parse_image_header(b).has_value());
    CHECK(cv::imdecode(b, cv::IMREAD_UNCHANGED).empty());
  }
}

TEST_CASE("pgm_comments_end_at_carriage_return_as_well_as_line_feed") {
  const cv::Mat m = pattern(12, 7);
  for (const char* eol : {"\n", "\r", "\r\n"}) {
    std::string head = std::string("P5\n# made by a test") + eol + "12 7\n# maxval next" + eol + "255\n";
    Buffer b(head.begin(), head.end());
    b.insert(b.end(), m.datastart, m.dataend);
    const auto [ours, opencv] = both_sizes(b);
    CHECK(opencv == cv::Size(12, 7));
    CHECK(ours == opencv);
  }
}

TEST_CASE("the header, limits and decoder all see one read of the file") {
  const cv::Mat m = pattern(40, 30);
  TempFile png("a.png", encode(".png", m));
  auto img = safe_input::read_gray_image(png.path);
  REQUIRE(img.has_value());
  CHECK(cv::norm(img.value(), m, cv::NORM_INF) == 0.0);
  TempFile pgm("a.pgm", encode(".pgm", m));
  REQUIRE(safe_input::read_gray_image(pgm.path).has_value());
  safe_input::ImageLimits small;
  small.max_file_bytes = 100;
  const auto big = safe_input::read_gray_image(png.path, small);
  REQUIRE_FALSE(big.has_value());
  CHECK(big.error().rfind("an image file of at most 100 bytes", 0) == 0);
}

TEST_CASE("a jpeg is refused from its header when only lossless images will do, before any decoding") {
  // The entropy-coded data is garbage: a decoder would fail; the format is refused first.
  Buffer b = encode(".jpg", pattern(20, 20));
  for (std::size_t i = b.size() - 40; i < b.size() - 2; ++i) b[i] = 0x5A;
  TempFile jpg("a.jpg", b);
  safe_input::ImageLimits lossless;
  lossless.lossless_only = true;
  const auto r = safe_input::read_gray_image(jpg.path, lossless);
  REQUIRE_FALSE(r.has_value());
  CHECK(r.error() == "a PNG or PGM (lossless) image, got a JPEG");
  // A JPEG declaring a huge frame is refused as a JPEG too, not decoded.
  Buffer huge;
  append(huge, {0xFF, 0xD8, 0xFF, 0xC0, 0x00, 0x0B, 0x08, 0xEA, 0x60, 0xEA, 0x60, 0x01, 0x01, 0x11, 0x00, 0xFF, 0xD9});
  TempFile h("huge.jpg", huge);
  CHECK(safe_input::read_gray_image(h.path, lossless).error() == "a PNG or PGM (lossless) image, got a JPEG");
  CHECK(safe_input::read_gray_image(h.path).error().find("got 60000x60000") != std::string::npos);
}

// ---- YAML on yaml-cpp's event API: what the walk sees that a tree loader hides ----

TEST_CASE("explicit_tags_are_refused_on_scalars_and_collections_even_the_non_specific_one") {
  for (const char* text : {"a: ! 5\n", "a: !!str 5\n", "a: !local x\n", "a: !!map {b: 1}\n", "a: !!seq [1]\n",
                           "a:\n  - !!int 3\n"}) {
    CAPTURE(text);
    const Error e = parse_err(text);
    CHECK(e.expected == "no YAML tags");
    CHECK(e.line >= 1);
  }
}

TEST_CASE("quoted_and_block_scalars_are_not_plain_and_plain_ones_are") {
  const Document d = parse_ok("a: \"5\"\nb: '5'\nc: |\n  5\nd: 5\n");
  CHECK_FALSE(d.find("a")->plain);
  CHECK_FALSE(d.find("b")->plain);
  CHECK_FALSE(d.find("c")->plain);
  CHECK(d.find("d")->plain);
  CHECK(d.find("d")->line == 5);
  CHECK_FALSE(safe_input::to_double(*d.find("a")).has_value());
  CHECK(safe_input::to_double(*d.find("d")) == doctest::Approx(5.0));
}

TEST_CASE("null_values_keep_their_text_and_an_empty_one_its_key_line") {
  const Document d = parse_ok("a: ~\nb: null\nc:\nd: 1\ne: [x, ~]\n");
  CHECK(d.find("a")->text == "~");
  CHECK(d.find("b")->text == "null");
  CHECK(d.find("c")->text.empty());
  CHECK(d.find("c")->line == 3);
  CHECK(safe_input::describe(*d.find("c")) == "nothing");
  CHECK(safe_input::describe(*d.find("b")) == "'null'");
  CHECK(d.find("d")->text == "1");
  CHECK(d.find("e")->items == std::vector<std::string>{"x", "~"});
}

TEST_CASE("nan_and_infinity_are_never_numbers") {
  const Document d = parse_ok("a: .nan\nb: .NaN\nc: -.inf\nd: .Inf\n");
  for (const char* k : {"a", "b", "c", "d"}) {
    CAPTURE(k);
    CHECK_FALSE(safe_input::to_double(*d.find(k)).has_value());
  }
}

TEST_CASE("an_alias_to_an_undefined_anchor_is_refused_as_an_alias") {
  const Error e = parse_err("a: 1\nb: *nowhere\n");
  CHECK(e.key == "b");
  CHECK(e.line == 2);
  CHECK(e.got == "an alias");
}

TEST_CASE("keys_must_be_plain_text_not_null_or_quoted") {
  CHECK(parse_err("~: 1\n").expected == "a plain key of letters, digits and _");
  CHECK(parse_err("\"a\": 1\n").expected == "a plain key of letters, digits and _");
  CHECK(parse_err("? [a]\n: 1\n").expected == "a plain key");
}

TEST_CASE("utf8_is_checked_before_parsing_and_a_byte_order_mark_is_accepted") {
  CHECK(parse_ok("\xEF\xBB\xBF" "a: 1\n").find("a")->text == "1");
  CHECK(parse_ok("a: caf\xC3\xA9\n").find("a")->text == "caf\xC3\xA9");
  for (const char* bad : {"a: \xC0\xAF\n", "a: \xED\xA0\x80\n", "a: \xF4\x90\x80\x80\n", "a: 1\nb: \xC3\n"}) {
    const Error e = parse_err(bad);
    CHECK(e.expected == "well-formed YAML (UTF-8 text)");
    CHECK(e.got.rfind("a byte that is not UTF-8", 0) == 0);
  }
  CHECK(parse_err("a: 1\nb: \xC3\n").line == 2);
}

TEST_CASE("syntax_errors_name_the_line_yaml_cpp_found_them_at") {
  const Error e = parse_err("a: 1\nb: {c: 1\n");
  CHECK(e.expected == "well-formed YAML (UTF-8 text)");
  CHECK(e.line >= 2);
  CHECK_FALSE(e.got.empty());
  // Left open at the end of the file: yaml-cpp alone would take them.
  for (const char* open : {"a: 1\nb: 'not closed\n", "b: \"not closed\n", "b: \"esc\\\"\n", "b: 'it''s\n"}) {
    CAPTURE(open);
    const Error q = parse_err(open);
    CHECK(q.got == "a quoted string that is never closed");
    CHECK(q.key == "b");
  }
  CHECK(parse_ok("b: 'it''s'\nc: \"q\\\"x\"\n").find("b")->text == "it's");
}
