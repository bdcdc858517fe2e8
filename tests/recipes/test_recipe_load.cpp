#include <doctest/doctest.h>

#include <opencv2/imgcodecs.hpp>

#include "recipe_fixture.hpp"
#include "recipes/load.hpp"
#include "recipes/schema.hpp"

namespace fs = std::filesystem;
using namespace recipes_test;

TEST_CASE("valid_recipe_loads_every_field") {
  TempDir tmp;
  const fs::path dir = write_valid_recipe(tmp.path(), "widget", 7);
  replace_in_file(dir / "recipe.yaml", "method: ncc", "method: l2");
  replace_in_file(dir / "recipe.yaml", "  size: true", "  size: false");
  const auto r = recipes::load_recipe(dir);
  REQUIRE_MESSAGE(r.has_value(), r.error().message());
  CHECK(r->name == "widget");
  CHECK(r->number == 7);
  CHECK(r->method == recipes::MatchMethod::l2);
  CHECK(r->min_score == doctest::Approx(0.8));
  CHECK(r->size_x_mm == doctest::Approx(20));
  CHECK(r->size_y_mm == doctest::Approx(16));
  CHECK(r->reasons.size == false);
  CHECK(r->reasons.defect == true);
  CHECK(r->template_image.type() == CV_8UC1);
  CHECK(cv::norm(r->template_image, sample_template(), cv::NORM_INF) == 0);
  REQUIRE(r->template_mask.size() == r->template_image.size());
  CHECK(cv::norm(r->template_mask, sample_mask(), cv::NORM_INF) == 0);
  CHECK(r->template_image_file.filename() == "template.png");
}

TEST_CASE("optional_keys_take_their_documented_defaults") {
  TempDir tmp;
  fs::create_directories(tmp.path() / "minimal");
  write_text(tmp.path() / "minimal" / "recipe.yaml",
             "schema_version: 1\nname: minimal\nnumber: 9\nsize: {x_mm: 10, y_mm: 5}\n"
             "template: {image: t.pgm}\n");
  REQUIRE(cv::imwrite((tmp.path() / "minimal" / "t.pgm").string(), sample_template()));
  const auto r = recipes::load_recipe(tmp.path() / "minimal");
  REQUIRE_MESSAGE(r.has_value(), r.error().message());
  const recipes::Recipe defaults;
  CHECK(r->method == defaults.method);
  CHECK(r->min_score == defaults.min_score);
  CHECK(r->max_parts_in_view == defaults.max_parts_in_view);
  CHECK(r->template_mask.empty());
}

TEST_CASE("to_yaml_output_loads_back_to_the_same_recipe") {
  TempDir tmp;
  const fs::path dir = write_valid_recipe(tmp.path(), "roundtrip", 12);
  replace_in_file(dir / "recipe.yaml", "min_score: 0.8", "min_score: 0.615");
  const auto a = recipes::load_recipe(dir);
  REQUIRE(a.has_value());
  write_text(dir / "recipe.yaml", recipes::to_yaml(a.value()));
  const auto b = recipes::load_recipe(dir);
  REQUIRE_MESSAGE(b.has_value(), b.error().message());
  CHECK(recipes::to_yaml(b.value()) == recipes::to_yaml(a.value()));
  CHECK(b->min_score == 0.615);
}

TEST_CASE("check_accepts_a_folder_or_its_recipe_yaml") {
  TempDir tmp;
  const fs::path dir = write_valid_recipe(tmp.path(), "either", 3);
  CHECK(recipes::check_recipe_path(dir).has_value());
  CHECK(recipes::check_recipe_path(dir / "recipe.yaml").has_value());
}
