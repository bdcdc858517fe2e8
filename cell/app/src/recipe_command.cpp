// `cell recipe list | show NAME | check PATH | schema`: the operator's view of the recipe library;
// `cell recipe switch NAME|NUMBER | active --control PATH`: the running cell's recipe.
#include <CLI/CLI.hpp>

#include <iostream>
#include <memory>

#include "cell/app/commands.hpp"
#include "cell/services/control_channel.hpp"
#include "recipes/library.hpp"
#include "recipes/schema.hpp"

namespace cell::app {

// The line and its services, as the commands and the composition root speak of them.
using namespace cell::line;
using namespace cell::services;
namespace {

struct RecipeOptions {
  std::string library = "recipes/products";
  std::string name;
  std::string path;
  std::string which;    // switch: a recipe name or product number
  std::string control;  // the running cell's control socket
};

// Longer than the cell takes to load a recipe and reach the next frame (its own limit is 5 s).
constexpr int kControlAnswerTimeoutMs = 15000;

// Sends one request to the running cell and prints its answer; a refusal (or no answer) exits 1.
void ask_cell(const std::string& control, const std::string& request) {
  std::string why;
  const auto reply = request_control(control, request, kControlAnswerTimeoutMs, why);
  if (!reply) {
    std::cerr << why << "\n";
    throw CLI::RuntimeError(2);
  }
  const bool refused = reply->rfind("refused", 0) == 0 || reply->rfind("error", 0) == 0;
  (refused ? std::cerr : std::cout) << *reply << "\n";
  if (refused) throw CLI::RuntimeError(1);
}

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
  auto* recipe = cli.add_subcommand("recipe", "list, show and check product recipes; switch the running cell's recipe");
  recipe->require_subcommand(1);
  auto* list = recipe->add_subcommand("list", "every recipe in the library, bad ones with why");
  auto* show = recipe->add_subcommand("show", "one recipe's keys as loaded (defaults filled in)");
  auto* check = recipe->add_subcommand("check", "validate a recipe folder or recipe.yaml");
  auto* schema = recipe->add_subcommand("schema", "print the table of recipe.yaml keys (Markdown)");
  auto* switch_to = recipe->add_subcommand(
      "switch", "switch the running cell (`cell run --control PATH`) to another recipe between parts");
  auto* active = recipe->add_subcommand("active", "the running cell's recipe and how often it was switched");
  switch_to->add_option("recipe", opt->which, "recipe name, or product number")->required();
  for (auto* sub : {switch_to, active})
    sub->add_option("--control", opt->control, "the cell's control socket (cell run --control)")->required();
  switch_to->footer("Exit status: 0 switched, 1 refused (the old recipe keeps running), 2 no answer from the cell.");
  switch_to->callback([opt] { ask_cell(opt->control, "switch " + opt->which); });
  active->callback([opt] { ask_cell(opt->control, "status"); });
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
