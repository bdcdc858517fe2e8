#include "recipes/library.hpp"

#include <algorithm>
#include <map>
#include <system_error>

namespace recipes {

namespace fs = std::filesystem;

RecipeLibrary::RecipeLibrary(fs::path root) : root_(std::move(root)) {}

std::vector<LibraryEntry> RecipeLibrary::list() const {
  std::vector<LibraryEntry> out;
  std::error_code ec;
  for (const auto& d : fs::directory_iterator(root_, ec)) {
    std::error_code ec2;
    if (!d.is_directory(ec2) || !fs::exists(d.path() / "recipe.yaml", ec2)) continue;
    LibraryEntry e{d.path().filename().string(), d.path(), std::nullopt, std::nullopt};
    auto r = load_recipe(d.path());
    if (r) e.recipe = std::move(r).value();
    else e.error = r.error();
    out.push_back(std::move(e));
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.name < b.name; });
  std::map<int, std::vector<LibraryEntry*>> by_number;
  for (auto& e : out)
    if (e.recipe) by_number[e.recipe->number].push_back(&e);
  for (auto& [number, entries] : by_number) {
    if (entries.size() < 2) continue;
    for (LibraryEntry* e : entries) {
      std::string others;
      for (LibraryEntry* o : entries)
        if (o != e) others += (others.empty() ? "" : ", ") + o->name;
      e->error = RecipeError{e->folder / "recipe.yaml", "number", 0,
                             "a product number unique in the library", std::to_string(number) +
                                 ", also used by " + others};
      e->recipe.reset();
    }
  }
  return out;
}

RecipeResult RecipeLibrary::load_by_name(const std::string& name) const {
  // The name is a folder name, never a path: no separators, no "..".
  const bool plain = !name.empty() && name != "." && name != ".." &&
                     name.find('/') == std::string::npos && name.find('\\') == std::string::npos;
  if (!plain) return RecipeError{root_, "", 0, "a recipe name (a folder in the library)", "'" + name + "'"};
  std::error_code ec;
  if (!fs::is_directory(root_ / name, ec))
    return RecipeError{root_ / name, "", 0, "a recipe folder in " + root_.string(),
                       "no recipe named '" + name + "'"};
  return load_recipe(root_ / name);
}

RecipeResult RecipeLibrary::load_by_number(int number) const {
  std::vector<LibraryEntry> found;
  for (auto& e : list())
    if ((e.recipe && e.recipe->number == number) ||
        (e.error && e.error->key == "number" && e.error->got.rfind(std::to_string(number) + ",", 0) == 0))
      found.push_back(std::move(e));
  if (found.empty())
    return RecipeError{root_, "number", 0, "a recipe with product number " + std::to_string(number),
                       "none in the library"};
  if (found.front().error) return *found.front().error;
  return std::move(*found.front().recipe);
}

std::optional<RecipeError> RecipeLibrary::select(RecipeResult r) {
  if (!r) return r.error();
  current_ = std::move(r).value();
  return std::nullopt;
}

std::optional<RecipeError> RecipeLibrary::select_by_name(const std::string& name) {
  return select(load_by_name(name));
}

std::optional<RecipeError> RecipeLibrary::select_by_number(int number) {
  return select(load_by_number(number));
}

}  // namespace recipes
