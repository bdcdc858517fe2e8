#include <doctest/doctest.h>

#include "recipe_fixture.hpp"
#include "recipes/library.hpp"

namespace fs = std::filesystem;
using namespace recipes_test;

TEST_CASE("library_lists_folders_sorted_and_marks_bad_ones") {
  TempDir tmp;
  write_valid_recipe(tmp.path(), "beta", 2);
  write_valid_recipe(tmp.path(), "alpha", 1);
  const fs::path bad = write_valid_recipe(tmp.path(), "gamma", 3);
  replace_in_file(bad / "recipe.yaml", "min_score: 0.8", "min_score: 2");
  fs::create_directories(tmp.path() / "not_a_recipe");
  const auto list = recipes::RecipeLibrary(tmp.path()).list();
  REQUIRE(list.size() == 3);
  CHECK(list[0].name == "alpha");
  CHECK(list[0].recipe.has_value());
  CHECK(list[1].name == "beta");
  CHECK(list[2].name == "gamma");
  CHECK_FALSE(list[2].recipe.has_value());
  REQUIRE(list[2].error.has_value());
  CHECK(list[2].error->key == "match.min_score");
}

TEST_CASE("two_recipes_with_one_number_are_both_refused") {
  TempDir tmp;
  write_valid_recipe(tmp.path(), "one", 5);
  write_valid_recipe(tmp.path(), "two", 5);
  recipes::RecipeLibrary lib(tmp.path());
  for (const auto& e : lib.list()) {
    CHECK_FALSE(e.recipe.has_value());
    REQUIRE(e.error.has_value());
    CHECK(e.error->message().find("unique") != std::string::npos);
  }
  CHECK(lib.select_by_number(5).has_value());
  CHECK(lib.current() == nullptr);
}

TEST_CASE("select_by_number_switches_and_a_failed_switch_keeps_the_current") {
  TempDir tmp;
  write_valid_recipe(tmp.path(), "can", 1);
  write_valid_recipe(tmp.path(), "gear", 2);
  recipes::RecipeLibrary lib(tmp.path());
  REQUIRE_FALSE(lib.select_by_number(1).has_value());
  CHECK(lib.current()->name == "can");
  REQUIRE_FALSE(lib.select_by_number(2).has_value());
  CHECK(lib.current()->name == "gear");
  const auto err = lib.select_by_number(99);
  REQUIRE(err.has_value());
  CHECK(err->message().find("product number 99") != std::string::npos);
  CHECK(lib.current()->name == "gear");
}

TEST_CASE("a_name_is_never_a_path") {
  TempDir tmp;
  write_valid_recipe(tmp.path(), "can", 1);
  recipes::RecipeLibrary lib(tmp.path() / "can");
  CHECK_FALSE(lib.load_by_name("..").has_value());
  CHECK_FALSE(lib.load_by_name("../can").has_value());
  CHECK_FALSE(lib.load_by_name("").has_value());
  CHECK(lib.load_by_name("nothing").error().message().find("no recipe named") != std::string::npos);
}
