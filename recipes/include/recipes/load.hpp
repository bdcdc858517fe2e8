#pragma once
// Loading and validating one recipe folder (recipe.yaml + template image + optional mask).
// A load either returns a complete Recipe or one RecipeError; it never throws and never
// half-fills anything the caller holds.
#include <cstdint>
#include <filesystem>
#include <string>

#include "recipes/recipe.hpp"
#include "safe_input/expected.hpp"
#include "safe_input/input_error.hpp"

namespace recipes {

// Stated limits (also in docs/recipes.md), checked before parsing or decoding.
inline constexpr std::uintmax_t kMaxRecipeFileBytes = 64 * 1024;
inline constexpr int kMaxRecipeNesting = 4;
inline constexpr std::uintmax_t kMaxTemplateFileBytes = 16u * 1024u * 1024u;
inline constexpr int kMaxTemplateSidePx = 2048;
inline constexpr int kMinTemplateSidePx = 8;
inline constexpr std::int64_t kMaxTemplatePixels = 2048 * 2048;

using RecipeError = safe_input::InputError;

using RecipeResult = safe_input::Expected<Recipe, RecipeError>;

// `folder` holds recipe.yaml; the recipe's name must equal the folder's name.
RecipeResult load_recipe(const std::filesystem::path& folder);

// Validate a recipe.yaml given by its path (for `cell recipe check PATH`: a folder or the file).
RecipeResult check_recipe_path(const std::filesystem::path& path);

}  // namespace recipes
