#pragma once
// The one table of recipe.yaml keys: type, unit, default, range, description, and how each is
// applied to a Recipe. The loader validates against it and docs/recipes.md is generated from it
// (`cell recipe schema`), so the two cannot drift apart (a test compares them).
#include <cstdint>
#include <span>
#include <string>

#include "recipes/recipe.hpp"

namespace recipes {

enum class KeyType { integer, number, boolean, text, choice, file };

// A value that passed the type check, before the range check.
struct KeyValue {
  std::int64_t i = 0;
  double d = 0.0;
  bool b = false;
  std::string s;
};

struct KeySpec {
  const char* key;            // dotted: "match.min_score"
  KeyType type;
  const char* unit;           // "" when unitless
  const char* default_text;   // nullptr = required
  double min;                 // integer/number: inclusive range; text: max length
  double max;
  const char* choices;        // choice: "l1|l2|ncc"; text: the allowed pattern in words
  const char* description;
  void (*apply)(Recipe&, const KeyValue&);
  std::string (*show)(const Recipe&);  // the value as it would be written in recipe.yaml
};

std::span<const KeySpec> recipe_keys();
const KeySpec* find_key(std::string_view key);

// "a number in [0, 1]", "one of l1, l2, ncc", ...: the expectation a message states.
std::string expectation(const KeySpec& k);

// The Markdown table of every key (the generated part of docs/recipes.md).
std::string schema_markdown();

// Every key with its value, as recipe.yaml would hold it (for `cell recipe show` and teach).
std::string to_yaml(const Recipe& r);

}  // namespace recipes
