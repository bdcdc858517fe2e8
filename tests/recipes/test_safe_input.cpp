#include <doctest/doctest.h>

#include <variant>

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
