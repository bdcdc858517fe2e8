// `cell show PART`: one part's whole record, with where its picture and clip are.
#include <iostream>
#include <memory>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "cell/app/commands.hpp"
#include "records_cli.hpp"

namespace cell::app {
namespace {

namespace rc = records_cli;

struct ShowOptions {
  std::string db;
  std::uint64_t part = 0;
  bool json = false;
};

// The file, or why it is not there.
std::string file_line(const std::string& path) {
  if (path.empty()) return "none";
  std::error_code ec;
  const auto absolute = std::filesystem::absolute(path, ec);
  const std::string shown = ec ? path : absolute.string();
  return std::filesystem::exists(path, ec) ? shown : shown + " (not there: dropped for want of disk, or removed by the budget)";
}

void print_part(const services::PartRecord& p) {
  const line::PartEvent& e = p.event;
  auto row = [](const char* key, const std::string& value) { std::cout << fmt::format("{:<16} {}\n", key, value); };
  row("record", std::to_string(p.seq));
  row("time", fmt::format("{} (shift {})", rc::local_time(p.time_ns), p.shift.empty() ? "-" : p.shift));
  row("run", fmt::format("{}, loop {}, sequence {}, part {}", p.run, p.batch, e.sequence, e.part_id));
  row("recipe", fmt::format("{} ({}), version {}, method {}", p.recipe, p.recipe_number,
                            p.recipe_version.empty() ? "-" : p.recipe_version, p.method.empty() ? "-" : p.method));
  row("verdict", e.verdict.accept ? "accept" : std::string("reject: ") + line::to_string(e.verdict.reason));
  row("score", fmt::format("{:.4f}", e.score));
  row("pose", fmt::format("x {:.2f} mm, y {:.2f} mm, angle {:.2f} deg", e.x_mm, e.y_mm, e.angle_deg));
  row("size", fmt::format("{:.2f} x {:.2f} mm (along x across)", e.size_along_mm, e.size_across_mm));
  if (p.outline)
    row("outline", fmt::format("x {:.1f}, y {:.1f}, {:.1f} x {:.1f} px", p.outline->x, p.outline->y, p.outline->width,
                               p.outline->height));
  row("defects", fmt::format("{}, {:.2f} mm2", e.defect_count, e.defect_area_mm2));
  for (const auto& d : p.defects)
    row("", fmt::format("box x {:.0f}, y {:.0f}, {:.0f} x {:.0f} px, {:.2f} mm2", d.box.x, d.box.y, d.box.width,
                        d.box.height, d.area_mm2));
  row("belt", fmt::format("travel {:.2f} mm at capture {:.3f} s; part at u {:.2f} mm, leading edge {:.2f} mm",
                          e.travel_at_capture_mm, plc_io::s_from_ns(e.capture_time), e.belt_u_mm, e.lead_u_mm));
  if (!e.verdict.accept) {
    std::string reject = !e.reject_scheduled ? "not scheduled: the verdict came after its strike point"
                         : !p.fired_s        ? "scheduled, not fired"
                                             : fmt::format("fired at {:.3f} s ({:.0f} ms after capture){}", *p.fired_s,
                                                           (*p.fired_s - plc_io::s_from_ns(e.capture_time)) * 1e3,
                                                           p.fire_ok && !*p.fire_ok ? ", refused by the output" : "");
    if (p.confirmed)
      reject += *p.confirmed ? fmt::format("; confirmed at {:.3f} s", p.confirmed_s.value_or(0.0)) : "; not confirmed";
    row("reject", reject);
  }
  row("processing", fmt::format("{:.3f} ms", e.processing_ms));
  row("picture", file_line(p.picture));
  row("clip", file_line(p.clip));
}

void run_show(const ShowOptions& o) {
  const auto store = rc::open_for_reading(o.db);
  const auto p = store.part(o.part);
  if (!p) throw CLI::ValidationError("PART", fmt::format("no record {} in {}", o.part, o.db));
  if (o.json) std::cout << rc::part_json(*p).dump(2) << '\n';
  else print_part(*p);
}

}  // namespace

void add_show_command(CLI::App& cli) {
  auto o = std::make_shared<ShowOptions>();
  auto* s = cli.add_subcommand("show", "print one part's record, with the paths of its picture and clip");
  s->add_option("PART", o->part, "the record's number (`cell events` lists them)")->required();
  s->add_option("--db", o->db, "event store (SQLite) written by the cell")->required();
  s->add_flag("--json", o->json, "as one JSON object");
  s->callback([o] { run_show(*o); });
}

}  // namespace cell::app
