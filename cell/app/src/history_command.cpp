// `cell history` and `cell counters`: what maintenance reads from the event store (and resets).
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <iostream>
#include <memory>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cell/app/commands.hpp"
#include "records_cli.hpp"

namespace cell::app {

using namespace cell::services;
namespace {

namespace rc = records_cli;

struct HistoryOptions {
  std::string db;
  std::size_t last = 20;
  bool rejects_only = false;
  std::string reason;
  bool json = false;
};

void print_history(const HistoryOptions& o) {
  const auto store = rc::open_for_reading(o.db);
  PartQuery q;
  q.limit = o.last;
  if (!o.reason.empty()) q.reason = o.reason;
  else if (o.rejects_only) q.accepted = false;
  const auto rows = store.parts(q);
  if (o.json) {
    for (const auto& r : rows) std::cout << rc::part_json(r).dump() << '\n';
    return;
  }
  std::cout << fmt::format("{:>8} {:<10} {:>12} {:>10} {:<8} {:<14} {:>6} {:>8}\n", "record", "recipe", "capture (s)",
                           "belt u mm", "verdict", "reason", "score", "defects");
  for (const auto& r : rows) {
    const line::PartEvent& e = r.event;
    std::cout << fmt::format("{:>8} {:<10} {:>12.3f} {:>10.1f} {:<8} {:<14} {:>6.3f} {:>8}\n", r.seq, r.recipe,
                             plc_io::s_from_ns(e.capture_time), e.belt_u_mm, e.verdict.accept ? "accept" : "reject",
                             line::to_string(e.verdict.reason), e.score, e.defect_count);
  }
}

struct CountersOptions {
  std::string db;
  bool json = false, lifetime = false, reset = false;
  std::optional<std::string> shift, recipe;  // "" = every one
  std::string why, who;
};

// Who resets: the name given, else the login that ran the command.
std::string who_resets(const std::string& given) {
  if (!given.empty()) return given;
  for (const char* var : {"SUDO_USER", "USER", "LOGNAME"})
    if (const char* v = std::getenv(var); v && *v) return v;
  return "maintenance";
}

void reset_counters(const CountersOptions& o) {
  if (o.why.empty()) throw CLI::ValidationError("--why", "a reset is recorded with why: say it");
  if (!std::filesystem::exists(o.db)) throw CLI::ValidationError("--db", "no event store at " + o.db);
  // Beside a running cell: SQLite serialises the two writers.
  EventStore store(o.db, EventStore::Access::maintenance);
  const auto now = std::chrono::duration_cast<std::chrono::nanoseconds>(
                       std::chrono::system_clock::now().time_since_epoch()).count();
  const CounterReset r{now, 0, who_resets(o.who), o.why};
  store.write(std::vector<StoreEntry>{r});
  std::cout << fmt::format("counters reset by {} ({}); the lifetime counters stand\n", r.who, r.why);
}

std::string short_name(std::string_view name) {
  if (name.starts_with("rejected.")) name.remove_prefix(9);
  if (name.starts_with("rejects_")) name.remove_prefix(8);
  return std::string(name.substr(0, 11));
}

void print_sets(const std::vector<CounterSet>& sets) {
  std::string header = fmt::format("{:<28}", "counters");
  for (const auto name : kCounterNames) header += fmt::format(" {:>11}", short_name(name));
  std::cout << header << '\n';
  for (const CounterSet& s : sets) {
    std::string line = fmt::format("{:<28}", s.key.empty() ? s.scope : s.scope + " " + s.key);
    for (const auto name : kCounterNames) line += fmt::format(" {:>11}", s.values.at(std::string(name)));
    std::cout << line << '\n';
  }
}

void print_counters(const CountersOptions& o) {
  if (o.reset) return reset_counters(o);
  const auto store = rc::open_for_reading(o.db);
  std::vector<CounterSet> sets;
  const bool chosen = o.lifetime || o.shift || o.recipe;
  if (o.lifetime || !chosen) sets = store.counters("lifetime");
  auto add = [&](const char* scope, const std::optional<std::string>& key, bool newest_only) {
    auto found = store.counters(scope);
    if (key && !key->empty()) std::erase_if(found, [&](const CounterSet& s) { return s.key != *key; });
    if (newest_only && found.size() > 1) found.resize(1);
    sets.insert(sets.end(), found.begin(), found.end());
  };
  // By default: the lifetime, the current (newest) shift, and every recipe.
  if (o.shift || !chosen) add("shift", o.shift, !chosen);
  if (o.recipe || !chosen) add("recipe", o.recipe, false);
  const auto resets = store.resets();
  if (o.json) {
    nlohmann::json j = nlohmann::json::array();
    for (const CounterSet& s : sets) j.push_back({{"scope", s.scope}, {"key", s.key}, {"counters", s.values}});
    nlohmann::json out{{"sets", j}};
    if (!resets.empty())
      out["last_reset"] = {{"time", rc::local_time(resets.back().time_ns)}, {"who", resets.back().who},
                           {"why", resets.back().why}, {"after_record", resets.back().after_seq}};
    std::cout << out.dump(2) << '\n';
    return;
  }
  print_sets(sets);
  if (!resets.empty())
    std::cout << fmt::format("last reset {} by {}: {} (after record {})\n", rc::local_time(resets.back().time_ns),
                             resets.back().who, resets.back().why, resets.back().after_seq);
}

}  // namespace

void add_history_command(CLI::App& cli) {
  auto o = std::make_shared<HistoryOptions>();
  auto* h = cli.add_subcommand("history", "list the most recent verdicts (the reject history) from the event store");
  h->add_option("--db", o->db, "event store (SQLite) written by the cell")->required();
  h->add_option("--last", o->last, "how many verdicts, newest first")->capture_default_str();
  h->add_flag("--rejects", o->rejects_only, "only rejects");
  h->add_option("--reason", o->reason, "only rejects for this reason")
      ->check(CLI::IsMember({"no_match", "low_score", "defect", "size", "not_inspected", "missing_hole"}));
  h->add_flag("--json", o->json, "one JSON object per line");
  h->callback([o] { print_history(*o); });

  auto c = std::make_shared<CountersOptions>();
  auto* cmd = cli.add_subcommand("counters",
                                 "print the counters from the event store: lifetime, per shift, per recipe (default: "
                                 "the lifetime, the current shift and every recipe); or reset them");
  cmd->add_option("--db", c->db, "event store (SQLite) written by the cell")->required();
  cmd->add_flag("--lifetime", c->lifetime, "the lifetime counters (never reset)");
  cmd->add_option("--shift", c->shift, "every shift, or the one starting at KEY (\"YYYY-MM-DD HH:MM\")")
      ->expected(0, 1)->default_str("");
  cmd->add_option("--recipe", c->recipe, "every recipe, or NAME")->expected(0, 1)->default_str("");
  cmd->add_flag("--json", c->json, "as one JSON object");
  cmd->add_flag("--reset", c->reset, "zero the shift and recipe counters (recorded with who and why)");
  cmd->add_option("--why", c->why, "with --reset: why (recorded)");
  cmd->add_option("--who", c->who, "with --reset: who (default: the login running the command)");
  cmd->callback([c] { print_counters(*c); });
}

}  // namespace cell::app
