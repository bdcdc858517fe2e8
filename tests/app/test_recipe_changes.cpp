// The PLC's recipe changes: found by number through an index of the library made once (and made
// again when the library changed under it), prepared on a worker thread where the newest request
// wins, at most one preparation per interval.
#include <doctest/doctest.h>

#include <chrono>
#include <thread>

#include "cell/services/recipe_control.hpp"
#include "recipe_fixture.hpp"

using cell::services::PreparedRecipe;
using cell::services::RecipeChangeWorker;
using cell::services::RecipeSwitcher;
using recipes_test::TempDir;

namespace {

calibration::BeltFrame frame() {
  calibration::BeltFrame f;
  f.px_per_mm = 3.0;
  return f;
}

// The worker's prepared recipe, waiting for it at most `bound`.
std::optional<PreparedRecipe> wait_prepared(RecipeChangeWorker& w, std::chrono::milliseconds bound) {
  const auto until = std::chrono::steady_clock::now() + bound;
  for (;;) {
    if (auto p = w.take_prepared()) return p;
    if (std::chrono::steady_clock::now() > until) return std::nullopt;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

}  // namespace

TEST_CASE("a product number is found through the index, and again after the library changed") {
  TempDir lib;
  const auto alpha = recipes_test::write_valid_recipe(lib.path(), "alpha", 11);
  recipes_test::write_valid_recipe(lib.path(), "beta", 12);
  const RecipeSwitcher switcher(lib.path(), frame());
  REQUIRE(switcher.prepare("11").inspector.has_value());
  CHECK(switcher.prepare("12").inspector->recipe().name == "beta");
  // alpha renumbered behind the running cell: 13 is found (not in the index: made again), 11 is gone.
  recipes_test::replace_in_file(alpha / "recipe.yaml", "number: 11", "number: 13");
  const auto renumbered = switcher.prepare("13");
  REQUIRE(renumbered.inspector.has_value());
  CHECK(renumbered.inspector->recipe().name == "alpha");
  const auto gone = switcher.prepare("11");
  CHECK_FALSE(gone.inspector.has_value());
  CHECK(gone.why.find("product number 11") != std::string::npos);
  // beta renumbered to 13 as well: two recipes share it, and the library's own refusal says so.
  recipes_test::replace_in_file(lib.path() / "beta" / "recipe.yaml", "number: 12", "number: 13");
  const auto shared = switcher.prepare("13");
  CHECK_FALSE(shared.inspector.has_value());
  CHECK(shared.why.find("13") != std::string::npos);
  CHECK_FALSE(switcher.prepare("12").inspector.has_value());
}

TEST_CASE("the newest recipe change wins: one asked for while another waits or is prepared replaces it") {
  TempDir lib;
  recipes_test::write_valid_recipe(lib.path(), "alpha", 11);
  recipes_test::write_valid_recipe(lib.path(), "beta", 12);
  const RecipeSwitcher switcher(lib.path(), frame());
  RecipeChangeWorker w(switcher, 0);
  w.request(11);
  w.request(12);
  const auto p = wait_prepared(w, std::chrono::seconds(30));
  REQUIRE(p.has_value());
  REQUIRE(p->inspector.has_value());
  CHECK(p->inspector->recipe().name == "beta");
  CHECK(w.requests() == 2);
  CHECK(w.superseded() == 1);  // 11: replaced while waiting, or dropped once 12 came during its preparation
  CHECK_FALSE(w.take_prepared().has_value());  // one outcome, for the newest
  // A refused number is prepared too: its outcome says why.
  w.request(99);
  const auto refused = wait_prepared(w, std::chrono::seconds(30));
  REQUIRE(refused.has_value());
  CHECK_FALSE(refused->inspector.has_value());
  CHECK(refused->why.find("99") != std::string::npos);
}

TEST_CASE("at most one recipe preparation starts per interval, and the worker stops at once meanwhile") {
  TempDir lib;
  recipes_test::write_valid_recipe(lib.path(), "alpha", 11);
  recipes_test::write_valid_recipe(lib.path(), "beta", 12);
  const RecipeSwitcher switcher(lib.path(), frame());
  RecipeChangeWorker w(switcher, plc_io::ns_from_s(60));
  w.request(11);
  REQUIRE(wait_prepared(w, std::chrono::seconds(30)).has_value());
  for (int i = 0; i < 20; ++i) w.request(12);  // a storm, inside the minute
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  CHECK_FALSE(w.take_prepared().has_value());
  CHECK(w.prepared() == 1);
  CHECK(w.requests() == 21);
  CHECK(w.superseded() == 19);
  // Leaving the scope joins the worker while it waits out the minute: the wait is interrupted.
}
