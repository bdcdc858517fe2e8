// `cell history` and `cell counters`: what maintenance reads from the event store.
#include <iostream>
#include <memory>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cell/app/commands.hpp"
#include "cell/services/event_store.hpp"

namespace cell::app {

// The line and its services, as the commands and the composition root speak of them.
using namespace cell::line;
using namespace cell::services;
namespace {

struct HistoryOptions {
  std::string db;
  std::size_t last = 20;
  bool rejects_only = false;
  std::string reason;
  bool json = false;
};

void print_history(const HistoryOptions& o) {
  if (!std::filesystem::exists(o.db)) throw CLI::ValidationError("--db", "no event store at " + o.db);
  EventStore store(o.db);
  const auto rows = store.history(o.last, o.rejects_only || !o.reason.empty(),
                                  o.reason.empty() ? std::nullopt : std::optional(o.reason));
  if (o.json) {
    for (const auto& r : rows) {
      std::cout << nlohmann::json{{"seq", r.seq}, {"recipe", r.recipe}, {"capture_time_s", r.capture_time_s},
                                  {"belt_u_mm", r.belt_u_mm}, {"verdict", r.verdict}, {"reason", r.reason},
                                  {"score", r.score}, {"defects", r.defects},
                                  {"defect_area_mm2", r.defect_area_mm2}}
                       .dump()
                << '\n';
    }
    return;
  }
  std::cout << fmt::format("{:>8} {:<10} {:>12} {:>10} {:<8} {:<14} {:>6} {:>8}\n", "seq", "recipe",
                           "capture (s)", "belt u mm", "verdict", "reason", "score", "defects");
  for (const auto& r : rows) {
    std::cout << fmt::format("{:>8} {:<10} {:>12.3f} {:>10.1f} {:<8} {:<14} {:>6.3f} {:>8}\n", r.seq, r.recipe,
                             r.capture_time_s, r.belt_u_mm, r.verdict, r.reason, r.score, r.defects);
  }
}

void print_counters(const std::string& db, bool json) {
  if (!std::filesystem::exists(db)) throw CLI::ValidationError("--db", "no event store at " + db);
  EventStore store(db);
  const auto counters = store.counters();
  if (json) {
    std::cout << nlohmann::json(counters).dump(2) << '\n';
    return;
  }
  for (const auto& [name, value] : counters) std::cout << fmt::format("{:<28} {:>10}\n", name, value);
}

}  // namespace

void add_history_command(CLI::App& cli) {
  auto o = std::make_shared<HistoryOptions>();
  auto* h = cli.add_subcommand("history", "list the most recent verdicts (the reject history) from the event store");
  h->add_option("--db", o->db, "event store (SQLite) written by the cell")->required();
  h->add_option("--last", o->last, "how many verdicts, newest first")->capture_default_str();
  h->add_flag("--rejects", o->rejects_only, "only rejects");
  h->add_option("--reason", o->reason, "only rejects for this reason")
      ->check(CLI::IsMember({"no_match", "low_score", "defect", "size", "not_inspected"}));
  h->add_flag("--json", o->json, "one JSON object per line");
  h->callback([o] { print_history(*o); });

  auto db = std::make_shared<std::string>();
  auto json = std::make_shared<bool>(false);
  auto* c = cli.add_subcommand("counters", "print the pass/fail counters from the event store");
  c->add_option("--db", *db, "event store (SQLite) written by the cell")->required();
  c->add_flag("--json", *json, "as one JSON object");
  c->callback([db, json] { print_counters(*db, *json); });
}

}  // namespace cell::app
