// `cell recipe list | show NAME | check PATH | schema`: the operator's view of the recipe library.
#include <CLI/CLI.hpp>

#include <iostream>
#include <memory>

#include "cell/app/commands.hpp"
#include "recipes/library.hpp"
#include "recipes/schema.hpp"

namespace cell::app {
namespace {

struct RecipeOptions {
  std::string library = "recipes/products";
  std::string name;
  std::string path;
};

void print_summary(const recipes::Recipe& r) {
  std::cout << r.number << "\t" << r.name << "\t" << recipes::to_string(r.method) << "\t"
            << r.size_x_mm << "x" << r.size_y_mm << " mm\t" << r.template_image.cols << "x"
            << r.template_image.rows << " px\t" << r.description << "\n";
}

void run_list(const RecipeOptions& o) {
  const auto entries = recipes::RecipeLibrary(o.library).list();
  if (entries.empty()) std::cerr << "no recipe folders in " << o.library << "\n";
  bool all_ok = true;
  std::cout << "number\tname\tmethod\tsize\ttemplate\tdescription\n";
  for (const auto& e : entries) {
    if (e.recipe) {
      print_summary(*e.recipe);
    } else {
      all_ok = false;
      std::cout << "-\t" << e.name << "\tBAD: " << e.error->message() << "\n";
    }
  }
  if (!all_ok) throw CLI::RuntimeError(1);
}

void run_show(const RecipeOptions& o) {
  const auto r = recipes::RecipeLibrary(o.library).load_by_name(o.name);
  if (!r) {
    std::cerr << r.error().message() << "\n";
    throw CLI::RuntimeError(1);
  }
  std::cout << "# " << r->folder.string() << " (template " << r->template_image.cols << "x"
            << r->template_image.rows << " px" << (r->template_mask.empty() ? "" : ", masked")
            << ")\n"
            << recipes::to_yaml(r.value());
}

void run_check(const RecipeOptions& o) {
  const auto r = recipes::check_recipe_path(o.path);
  if (!r) {
    std::cerr << r.error().message() << "\n";
    throw CLI::RuntimeError(1);
  }
  std::cout << "ok: " << r->name << " (number " << r->number << ") in " << r->folder.string() << "\n";
}

}  // namespace

void add_recipe_command(CLI::App& cli) {
  auto opt = std::make_shared<RecipeOptions>();
  auto* recipe = cli.add_subcommand("recipe", "list, show and check product recipes");
  recipe->require_subcommand(1);
  auto* list = recipe->add_subcommand("list", "every recipe in the library, bad ones with why");
  auto* show = recipe->add_subcommand("show", "one recipe's keys as loaded (defaults filled in)");
  auto* check = recipe->add_subcommand("check", "validate a recipe folder or recipe.yaml");
  auto* schema = recipe->add_subcommand("schema", "print the table of recipe.yaml keys (Markdown)");
  for (auto* sub : {list, show})
    sub->add_option("--library", opt->library, "recipe library folder")->capture_default_str();
  show->add_option("name", opt->name, "recipe name (its folder's name)")->required();
  check->add_option("path", opt->path, "recipe folder or its recipe.yaml")->required();
  list->callback([opt] { run_list(*opt); });
  show->callback([opt] { run_show(*opt); });
  check->callback([opt] { run_check(*opt); });
  schema->callback([] { std::cout << recipes::schema_markdown(); });
}

}  // namespace cell::app
