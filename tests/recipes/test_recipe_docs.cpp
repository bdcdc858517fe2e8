// docs/recipes.md holds the generated key table between two markers; the loader's table and
// the docs must agree exactly (regenerate with `cell recipe schema`).
#include <doctest/doctest.h>

#include <fstream>
#include <sstream>

#include "recipes/load.hpp"
#include "recipes/schema.hpp"

TEST_CASE("docs_recipes_md_lists_exactly_the_loaders_keys") {
  std::ifstream in(std::string(CELL_SOURCE_DIR) + "/docs/recipes.md");
  REQUIRE(in.good());
  std::ostringstream s;
  s << in.rdbuf();
  const std::string doc = s.str();
  const std::string begin = "<!-- BEGIN GENERATED: cell recipe schema -->\n";
  const std::string end = "<!-- END GENERATED -->";
  const auto b = doc.find(begin);
  const auto e = doc.find(end);
  REQUIRE(b != std::string::npos);
  REQUIRE(e != std::string::npos);
  CHECK(doc.substr(b + begin.size(), e - b - begin.size()) == recipes::schema_markdown());
  // The stated limits appear in the docs with the loader's values.
  CHECK(doc.find(std::to_string(recipes::kMaxRecipeFileBytes) + " bytes") != std::string::npos);
  CHECK(doc.find(std::to_string(recipes::kMaxTemplateSidePx) + "x" +
                 std::to_string(recipes::kMaxTemplateSidePx)) != std::string::npos);
}

TEST_CASE("documented_defaults_equal_the_recipe_struct_defaults") {
  const recipes::Recipe defaults;
  for (const auto& k : recipes::recipe_keys()) {
    if (k.default_text == nullptr) continue;
    CAPTURE(k.key);
    CHECK(k.show(defaults) == k.default_text);
  }
}
