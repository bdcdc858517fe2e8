#pragma once
// A recipe library: one folder per product under a root (recipes/products/ for the shipped ones).
// It keeps the recipe in use; a failed switch leaves it untouched.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "recipes/load.hpp"

namespace recipes {

struct LibraryEntry {
  std::string name;                 // the folder's name
  std::filesystem::path folder;
  std::optional<Recipe> recipe;     // set when it loads
  std::optional<RecipeError> error; // set when it does not
};

class RecipeLibrary {
 public:
  explicit RecipeLibrary(std::filesystem::path root);

  // Every sub-folder that holds a recipe.yaml, sorted by name, each loaded and checked; two
  // recipes with the same number are both marked bad (the PLC could not tell them apart).
  std::vector<LibraryEntry> list() const;

  RecipeResult load_by_name(const std::string& name) const;
  RecipeResult load_by_number(int number) const;

  // Switch the current recipe. On failure the current one stays and the error is returned.
  std::optional<RecipeError> select_by_name(const std::string& name);
  std::optional<RecipeError> select_by_number(int number);

  const Recipe* current() const { return current_ ? &*current_ : nullptr; }
  const std::filesystem::path& root() const { return root_; }

 private:
  std::optional<RecipeError> select(RecipeResult r);

  std::filesystem::path root_;
  std::optional<Recipe> current_;
};

}  // namespace recipes
