// `cell recipe list|show|check|schema` run as the operator runs them, and the shipped library.
#include <doctest/doctest.h>

#include <sys/wait.h>

#include <array>
#include <cstdio>

#include "recipe_fixture.hpp"
#include "recipes/library.hpp"
#include "support/command.hpp"

using cell_tests::CommandRun;
using cell_tests::run_cell;

namespace fs = std::filesystem;
using namespace recipes_test;

namespace {
const fs::path kShipped = fs::path(CELL_SOURCE_DIR) / "recipes" / "products";
}  // namespace

TEST_CASE("shipped_recipes_load_and_have_distinct_numbers") {
  const auto list = recipes::RecipeLibrary(kShipped).list();
  REQUIRE(list.size() >= 2);
  for (const auto& e : list) {
    CAPTURE(e.name);
    REQUIRE_MESSAGE(e.recipe.has_value(), e.error->message());
    CHECK(fs::exists(e.folder / "README.md"));
    CHECK(read_text(e.folder / "README.md").find("cell teach --good") != std::string::npos);
  }
  recipes::RecipeLibrary lib(kShipped);
  CHECK_FALSE(lib.select_by_name("gear20").has_value());
  CHECK(lib.current()->number == 2);
  CHECK_FALSE(lib.select_by_number(1).has_value());
  CHECK(lib.current()->name == "can330");
}

TEST_CASE("recipe_subcommands_report_and_exit_by_the_result") {
  const CommandRun list = run_cell("recipe list --library " + kShipped.string());
  CHECK(list.status == 0);
  CHECK(list.out.find("gear20") != std::string::npos);
  CHECK(list.out.find("can330") != std::string::npos);
  const CommandRun show = run_cell("recipe show gear20 --library " + kShipped.string());
  CHECK(show.status == 0);
  CHECK(show.out.find("min_score:") != std::string::npos);

  TempDir tmp;
  const fs::path bad = write_valid_recipe(tmp.path(), "bad", 2);
  CHECK(run_cell("recipe check " + bad.string()).status == 0);
  replace_in_file(bad / "recipe.yaml", "min_score: 0.8", "min_score: 7");
  const CommandRun check = run_cell("recipe check " + (bad / "recipe.yaml").string());
  CHECK(check.status == 1);
  CHECK(check.out.find("recipe.yaml:7: match.min_score: expected a number in [0, 1], got '7'") != std::string::npos);
  const CommandRun lst = run_cell("recipe list --library " + tmp.path().string());
  CHECK(lst.status == 1);
  CHECK(lst.out.find("BAD:") != std::string::npos);
  CHECK(run_cell("recipe schema").out.find("| `match.min_score` |") != std::string::npos);
}
