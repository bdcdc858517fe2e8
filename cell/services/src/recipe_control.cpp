#include "cell/services/recipe_control.hpp"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <exception>
#include <memory>

#include "cell/line/cell_loop.hpp"
#include "recipes/library.hpp"

namespace cell::services {

using namespace line;  // the line's types, as the services speak of them
namespace {

// A product number is what the PLC sends: decimal digits only. Anything else is a recipe name.
std::optional<int> as_product_number(const std::string& which) {
  if (which.empty() || which.size() > 5) return std::nullopt;
  if (!std::all_of(which.begin(), which.end(), [](unsigned char c) { return std::isdigit(c) != 0; }))
    return std::nullopt;
  return std::stoi(which);
}

std::string trimmed(const std::string& s) {
  const auto first = s.find_first_not_of(" \t\r");
  if (first == std::string::npos) return "";
  return s.substr(first, s.find_last_not_of(" \t\r") - first + 1);
}

}  // namespace

RecipeSwitcher::RecipeSwitcher(std::filesystem::path library, calibration::BeltFrame frame)
    : library_(std::move(library)), frame_(frame) {}

PreparedRecipe RecipeSwitcher::prepare(const std::string& which) const {
  PreparedRecipe p;
  p.asked = which;
  const recipes::RecipeLibrary library(library_);
  const auto number = as_product_number(which);
  auto r = number ? library.load_by_number(*number) : library.load_by_name(which);
  if (!r) {
    p.why = r.error().message();
    return p;
  }
  try {
    p.inspector.emplace(r.value(), frame_);
  } catch (const std::exception& e) {
    p.why = "recipe " + which + ": " + e.what();
  }
  return p;
}

SwitchOutcome RecipeSwitcher::apply(CellLoop& loop, PreparedRecipe prepared, const std::string& who) {
  SwitchOutcome out;
  if (!prepared.inspector) {
    out.why = prepared.why;
    out.reply = "refused: " + prepared.why + "; " + active_label() + " stays active";
  } else {
    const std::string from = active_label();
    active_name_ = prepared.inspector->recipe().name;
    active_number_ = prepared.inspector->recipe().number;
    loop.switch_recipe(std::move(*prepared.inspector));
    switched_by_ = who;
    out.switched = true;
    out.reply = "switched: " + from + " -> " + active_label() + " after part sequence " +
                std::to_string(last_sequence_) + " (parts judged so far keep their verdicts; every part not "
                "yet judged, in view or coming, is judged by " + active_name_ + "); switches " +
                std::to_string(loop.counters().recipe_switches);
  }
  std::fprintf(stderr, "recipe (%s, asked for '%s'): %s\n", who.c_str(), prepared.asked.c_str(), out.reply.c_str());
  return out;
}

SwitchOutcome RecipeSwitcher::switch_to(CellLoop& loop, const std::string& which, const std::string& who) {
  return apply(loop, prepare(which), who);
}

void RecipeSwitcher::started(const recipes::Recipe& recipe) {
  active_name_ = recipe.name;
  active_number_ = recipe.number;
  last_sequence_ = 0;
}

std::string RecipeSwitcher::active_label() const {
  return active_name_ + " (" + std::to_string(active_number_) + ")";
}

std::string RecipeSwitcher::status(const CellLoop& loop) const {
  return "active: " + active_label() + "; switches " + std::to_string(loop.counters().recipe_switches) +
         "; last part sequence " + std::to_string(last_sequence_);
}

ControlDecision decide_control_request(RecipeSwitcher& switcher, const std::string& request) {
  const std::string line = trimmed(request);
  const auto space = line.find(' ');
  const std::string verb = line.substr(0, space);
  const std::string arg = space == std::string::npos ? "" : trimmed(line.substr(space + 1));
  ControlDecision d;
  if (verb == "status" && arg.empty()) {
    d.work = [&switcher](CellLoop& loop) { return switcher.status(loop); };
  } else if (verb == "switch" && !arg.empty() && arg.find(' ') == std::string::npos) {
    // Loaded and built here, on the channel's thread; only the swap waits for the frame loop.
    auto prepared = std::make_shared<PreparedRecipe>(switcher.prepare(arg));
    d.work = [&switcher, prepared](CellLoop& loop) {
      return switcher.apply(loop, std::move(*prepared), "control channel").reply;
    };
  } else {
    d.immediate = "error: unknown request '" + line + "' (expected: switch NAME|NUMBER, or status)";
  }
  return d;
}

}  // namespace cell::services
