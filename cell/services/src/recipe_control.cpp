#include "cell/services/recipe_control.hpp"

#include <algorithm>
#include <cctype>
#include <exception>
#include <fstream>
#include <functional>
#include <iterator>
#include <vector>
#include <chrono>
#include <memory>
#include <utility>

#include <pthread.h>

#include "cell/line/cell_loop.hpp"
#include "plc_io/log.hpp"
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

void RecipeSwitcher::index(const recipes::RecipeLibrary& library) const {
  std::map<int, Indexed> made;
  for (recipes::LibraryEntry& e : library.list()) {
    if (e.recipe) {
      made[e.recipe->number] = {e.name, std::nullopt};
    } else if (e.error && e.error->key == "number") {
      // Two recipes with one number are both refused; the library says which in the error.
      const auto comma = e.error->got.find(',');
      const auto n = as_product_number(e.error->got.substr(0, comma));
      if (n) made[*n] = {e.name, *e.error};
    }
  }
  index_ = std::move(made);
}

std::size_t RecipeSwitcher::library_text_hash() const {
  // The recipe files' text only (no template is read or decoded): a change of any number, a folder
  // added, removed or renamed changes the hash, and the index is made again.
  std::vector<std::filesystem::path> files;
  std::error_code ec;
  for (const auto& d : std::filesystem::directory_iterator(library_, ec)) {
    if (std::filesystem::exists(d.path() / "recipe.yaml", ec)) files.push_back(d.path() / "recipe.yaml");
  }
  std::sort(files.begin(), files.end());
  std::string all;
  for (const auto& f : files) {
    std::ifstream in(f, std::ios::binary);
    all += f.string();
    all += '\0';
    all.append(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    all += '\0';
  }
  return std::hash<std::string>{}(all);
}

recipes::RecipeResult RecipeSwitcher::load_number(const recipes::RecipeLibrary& library, int number) const {
  const std::size_t text_hash = library_text_hash();
  for (int attempt = 0; attempt < 2; ++attempt) {
    Indexed found;
    {
      std::lock_guard lock(index_mutex_);
      if (!index_ || attempt > 0 || text_hash != index_text_hash_) {
        index(library);
        index_text_hash_ = text_hash;
      }
      const auto it = index_->find(number);
      if (it == index_->end()) {
        if (attempt == 0) continue;                // added since the index was made?
        return library.load_by_number(number);     // the library's own refusal
      }
      found = it->second;
    }
    if (found.error) return *found.error;
    auto r = library.load_by_name(found.name);
    if (r && r.value().number == number) return r;
    // The folder changed since it was indexed: index again, once.
  }
  return library.load_by_number(number);
}

PreparedRecipe RecipeSwitcher::prepare(const std::string& which) const {
  PreparedRecipe p;
  p.asked = which;
  const recipes::RecipeLibrary library(library_);
  const auto number = as_product_number(which);
  auto r = number ? load_number(library, *number) : library.load_by_name(which);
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
  const auto log = plc_io::logger("recipe");
  log->log(out.switched ? spdlog::level::info : spdlog::level::warn, "recipe ({}, asked for '{}'): {}", who,
           prepared.asked, out.reply);
  return out;
}

RecipeChangeWorker::RecipeChangeWorker(const RecipeSwitcher& switcher, plc_io::TimeNs min_interval_ns)
    : switcher_(switcher), min_interval_ns_(min_interval_ns), thread_([this] { run(); }) {}

RecipeChangeWorker::~RecipeChangeWorker() {
  {
    std::lock_guard lock(mutex_);
    running_ = false;
  }
  wake_.notify_all();
  thread_.join();
}

void RecipeChangeWorker::request(int number) {
  {
    std::lock_guard lock(mutex_);
    ++requests_;
    if (asked_) ++superseded_;
    asked_ = number;
  }
  wake_.notify_all();
}

std::optional<PreparedRecipe> RecipeChangeWorker::take_prepared() {
  std::lock_guard lock(mutex_);
  return std::exchange(ready_, std::nullopt);
}

std::uint64_t RecipeChangeWorker::requests() const {
  std::lock_guard lock(mutex_);
  return requests_;
}

std::uint64_t RecipeChangeWorker::prepared() const {
  std::lock_guard lock(mutex_);
  return prepared_;
}

std::uint64_t RecipeChangeWorker::superseded() const {
  std::lock_guard lock(mutex_);
  return superseded_;
}

void RecipeChangeWorker::run() {
  pthread_setname_np(pthread_self(), "recipe-change");
  using clock = std::chrono::steady_clock;
  auto next_start = clock::now();
  std::unique_lock lock(mutex_);
  for (;;) {
    wake_.wait(lock, [&] { return !running_ || asked_; });
    if (!running_) return;
    // The rate limit: requests that come meanwhile replace the one waiting.
    if (wake_.wait_until(lock, next_start, [&] { return !running_; })) return;
    const int number = *std::exchange(asked_, std::nullopt);
    next_start = clock::now() + std::chrono::nanoseconds(min_interval_ns_);
    lock.unlock();
    PreparedRecipe p = switcher_.prepare(std::to_string(number));  // the slow part, off the frame thread
    lock.lock();
    ++prepared_;
    if (ready_) ++superseded_;  // never applied: this newer one stands for it
    if (asked_) {
      ++superseded_;            // a newer request came while this was prepared
      continue;
    }
    ready_ = std::move(p);
  }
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
