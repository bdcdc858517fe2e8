// `cell events`: the records searched by time, reason, recipe and verdict (the seed's event
// search instead of a tape), or the cell's own events (--cell).
#include <chrono>
#include <iostream>
#include <memory>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "cell/app/commands.hpp"
#include "records_cli.hpp"

namespace cell::app {
namespace {

namespace rc = records_cli;

struct EventsOptions {
  std::string db, since, until, reason, recipe, verdict, kind;
  std::size_t limit = 100;
  std::string format = "table";
  bool cell = false, oldest_first = false;
};

std::int64_t now_ns() {
  using namespace std::chrono;
  return duration_cast<nanoseconds>(system_clock::now().time_since_epoch()).count();
}

void print_parts(const std::vector<services::PartRecord>& parts, const std::string& format) {
  if (format == "json") {
    for (const auto& p : parts) std::cout << rc::part_json(p).dump() << '\n';
    return;
  }
  if (format == "csv") {
    std::cout << rc::csv_line(rc::part_csv_header()) << '\n';
    for (const auto& p : parts) std::cout << rc::csv_line(rc::part_csv_row(p)) << '\n';
    return;
  }
  std::cout << fmt::format("{:>9}  {:<23}  {:<8}  {:<7}  {:<13}  {:>6}  {:>7}  {:>7}  {:<11}  {}\n", "record", "time",
                           "recipe", "verdict", "reason", "score", "angle", "defects", "reject", "picture");
  for (const auto& p : parts) {
    const line::PartEvent& e = p.event;
    std::cout << fmt::format("{:>9}  {:<23}  {:<8}  {:<7}  {:<13}  {:>6.3f}  {:>7.1f}  {:>7}  {:<11}  {}\n", p.seq,
                             rc::local_time(p.time_ns), p.recipe, e.verdict.accept ? "accept" : "reject",
                             line::to_string(e.verdict.reason), e.score, e.angle_deg, e.defect_count,
                             rc::reject_outcome(p), p.picture);
  }
  std::cout << fmt::format("{} record(s)\n", parts.size());
}

void print_cell_events(const std::vector<services::CellEvent>& events, const std::string& format) {
  for (const auto& e : events) {
    if (format == "json") {
      std::cout << nlohmann::json{{"id", e.id}, {"time", rc::local_time(e.time_ns)}, {"time_ns", e.time_ns},
                                  {"run", e.run}, {"kind", e.kind}, {"who", e.who}, {"recipe", e.recipe},
                                  {"shift", e.shift}, {"detail", e.detail}}.dump()
                << '\n';
    } else if (format == "csv") {
      std::cout << rc::csv_line({std::to_string(e.id), rc::local_time(e.time_ns), std::to_string(e.run), e.kind, e.who,
                                 e.recipe, e.detail})
                << '\n';
    } else {
      std::cout << fmt::format("{:>6}  {:<23}  run {:<4}  {:<18}  {:<16}  {}\n", e.id, rc::local_time(e.time_ns), e.run,
                               e.kind, e.who.empty() ? "-" : e.who, e.detail);
    }
  }
}

void run_events(const EventsOptions& o) {
  const std::int64_t now = now_ns();
  std::optional<std::int64_t> since, until;
  if (!o.since.empty()) since = rc::parse_time_ns(o.since, "--since", now);
  if (!o.until.empty()) until = rc::parse_time_ns(o.until, "--until", now);
  const auto store = rc::open_for_reading(o.db);
  if (o.cell) {
    services::EventQuery q;
    q.since_ns = since;
    q.until_ns = until;
    if (!o.kind.empty()) q.kind = o.kind;
    q.limit = o.limit;
    print_cell_events(store.events(q), o.format);
    return;
  }
  services::PartQuery q;
  q.since_ns = since;
  q.until_ns = until;
  if (!o.reason.empty()) q.reason = o.reason;
  if (!o.recipe.empty()) q.recipe = o.recipe;
  if (!o.verdict.empty()) q.accepted = o.verdict == "accept";
  q.limit = o.limit;
  q.oldest_first = o.oldest_first;
  print_parts(store.parts(q), o.format);
}

}  // namespace

void add_events_command(CLI::App& cli) {
  auto o = std::make_shared<EventsOptions>();
  auto* e = cli.add_subcommand("events", "search the records: parts by time, reason, recipe and verdict, or the cell's events");
  e->add_option("--db", o->db, "event store (SQLite) written by the cell")->required();
  e->add_option("--since", o->since,
                "from this time on: YYYY-MM-DD[ HH:MM[:SS]] local (Z: UTC), now, or back from now: -30m, -8h, -7d");
  e->add_option("--until", o->until, "before this time (same forms)");
  e->add_option("--reason", o->reason, "only rejects for this reason (none: accepts)")
      ->check(CLI::IsMember({"none", "no_match", "low_score", "defect", "size", "not_inspected", "missing_hole"}));
  e->add_option("--recipe", o->recipe, "only parts judged by this recipe");
  e->add_option("--verdict", o->verdict, "only accepts or only rejects")->check(CLI::IsMember({"accept", "reject"}));
  e->add_option("--limit", o->limit, "at most this many, newest first")->capture_default_str()->check(CLI::Range(1, 100000000));
  e->add_flag("--oldest-first", o->oldest_first, "the oldest of the range first");
  e->add_option("--format", o->format, "table, csv (with a header) or json (one object a line)")
      ->capture_default_str()->check(CLI::IsMember({"table", "csv", "json"}));
  e->add_flag("--cell", o->cell, "the cell's events instead: start, stop, recipe_change, fault, recovery, counter_reset, ...");
  e->add_option("--kind", o->kind, "with --cell: only events of this kind");
  e->callback([o] { run_events(*o); });
}

}  // namespace cell::app
