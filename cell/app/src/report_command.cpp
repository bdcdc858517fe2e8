// `cell report`: a run or a shift from the records as one HTML page a maintenance lead would print:
// counters by recipe and reason, rejects by reason over time, score histograms per recipe with the
// recipe's threshold drawn, the reject position error and the processing time (where the records
// keep them), and the changes made. The plots are SVG written here; the page needs nothing else.
#include <algorithm>
#include <cmath>
#include <ctime>
#include <fstream>
#include <map>
#include <optional>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "cell/app/commands.hpp"
#include "cell/app/line_file.hpp"
#include "cell/services/records_view.hpp"
#include "recipes/library.hpp"

namespace cell::app {
namespace {

using services::EventRow;

constexpr const char* kReasons[] = {"no_match", "low_score", "defect", "size", "not_inspected", "missing_hole"};
constexpr const char* kReasonColours[] = {"#7c3aed", "#f59e0b", "#dc2626", "#2563eb", "#6b7280"};

std::string esc(const std::string& s) {
  std::string o;
  for (char c : s) o += c == '<' ? "&lt;" : c == '>' ? "&gt;" : c == '&' ? "&amp;" : std::string(1, c);
  return o;
}

std::string local_time(double unix_s, const char* format = "%Y-%m-%d %H:%M:%S") {
  const auto t = static_cast<std::time_t>(unix_s);
  std::tm tm{};
  localtime_r(&t, &tm);
  char buf[64];
  std::strftime(buf, sizeof buf, format, &tm);
  return buf;
}

// "unix seconds" or local "YYYY-MM-DDTHH:MM[:SS]".
double parse_time(const std::string& text, const char* option) {
  std::size_t used = 0;
  try {
    const double v = std::stod(text, &used);
    if (used == text.size()) return v;
  } catch (const std::exception&) {
  }
  std::tm tm{};
  const char* end = strptime(text.c_str(), "%Y-%m-%dT%H:%M:%S", &tm);
  if (end == nullptr || *end != '\0') {
    tm = {};
    end = strptime(text.c_str(), "%Y-%m-%dT%H:%M", &tm);
  }
  if (end == nullptr || *end != '\0')
    throw std::runtime_error(fmt::format("{} '{}': expected unix seconds or YYYY-MM-DDTHH:MM[:SS] (local time)", option, text));
  tm.tm_isdst = -1;
  return static_cast<double>(std::mktime(&tm));
}

struct Svg {
  int w = 640, h = 240, left = 52, right = 12, top = 14, bottom = 34;
  std::string body;
  double x0 = 0, x1 = 1, y1 = 1;
  double sx(double x) const { return left + (x - x0) / std::max(x1 - x0, 1e-12) * (w - left - right); }
  double sy(double y) const { return h - bottom - y / std::max(y1, 1e-12) * (h - top - bottom); }
  void rect(double xa, double xb, double ya, double yb, const char* fill) {
    body += fmt::format("<rect x='{:.1f}' y='{:.1f}' width='{:.1f}' height='{:.1f}' fill='{}'/>", sx(xa), sy(yb),
                        std::max(0.5, sx(xb) - sx(xa) - 0.5), std::max(0.0, sy(ya) - sy(yb)), fill);
  }
  void vline(double x, const char* colour, const std::string& label) {
    body += fmt::format("<line x1='{0:.1f}' x2='{0:.1f}' y1='{1}' y2='{2}' stroke='{3}' stroke-width='2' stroke-dasharray='5,3'/>"
                        "<text x='{4:.1f}' y='{5}' fill='{3}'>{6}</text>", sx(x), top, h - bottom, colour, sx(x) + 4, top + 10,
                        esc(label));
  }
  std::string done(const std::function<std::string(double)>& xlabel, const std::string& ylabel) {
    std::string axes = fmt::format("<line x1='{0}' y1='{1}' x2='{2}' y2='{1}' stroke='#333'/><line x1='{0}' y1='{3}' x2='{0}' "
                                   "y2='{1}' stroke='#333'/>", left, h - bottom, w - right, top);
    for (int i = 0; i <= 4; ++i) {
      const double y = y1 * i / 4;
      axes += fmt::format("<text x='4' y='{:.1f}'>{}</text>", sy(y) + 4, y1 >= 8 ? fmt::format("{:.0f}", y) : fmt::format("{:.2f}", y));
    }
    for (int i = 0; i <= 4; ++i) {
      const double x = x0 + (x1 - x0) * i / 4;
      axes += fmt::format("<text x='{:.1f}' y='{}' text-anchor='middle'>{}</text>", sx(x), h - bottom + 14, esc(xlabel(x)));
    }
    axes += fmt::format("<text x='{}' y='{}' text-anchor='middle'>{}</text>", (left + w - right) / 2, h - 4, esc(ylabel));
    return fmt::format("<svg xmlns='http://www.w3.org/2000/svg' width='{}' height='{}' font-size='11' font-family='sans-serif'>"
                       "{}{}</svg>", w, h, axes, body);
  }
};

std::string note(const std::string& s) { return "<p class='note'>" + esc(s) + "</p>"; }

// Rejects per reason per time bucket, stacked.
std::string rejects_over_time(const std::vector<EventRow>& rows, double from, double to) {
  const double span = std::max(to - from, 60.0);
  const double bucket = std::max(1.0, std::ceil(span / 48.0));
  const auto n = static_cast<std::size_t>(std::ceil(span / bucket));
  std::vector<std::array<int, 5>> counts(n + 1, std::array<int, 5>{});
  for (const EventRow& e : rows) {
    if (e.verdict != "reject") continue;
    const auto b = static_cast<std::size_t>(std::clamp((e.time_unix_s - from) / bucket, 0.0, static_cast<double>(n)));
    for (std::size_t r = 0; r < 5; ++r)
      if (e.reason == kReasons[r]) ++counts[b][r];
  }
  Svg svg;
  svg.x0 = from;
  svg.x1 = from + bucket * static_cast<double>(n + 1);
  for (const auto& c : counts) svg.y1 = std::max(svg.y1, static_cast<double>(c[0] + c[1] + c[2] + c[3] + c[4]));
  for (std::size_t b = 0; b < counts.size(); ++b) {
    double base = 0;
    for (std::size_t r = 0; r < 5; ++r) {
      if (counts[b][r] == 0) continue;
      const double x = from + bucket * static_cast<double>(b);
      svg.rect(x, x + bucket, base, base + counts[b][r], kReasonColours[r]);
      base += counts[b][r];
    }
  }
  std::string legend;
  for (std::size_t r = 0; r < 5; ++r) legend += fmt::format("<span style='color:{}'>&#9632; {}</span> ", kReasonColours[r], kReasons[r]);
  return svg.done([](double x) { return local_time(x, "%H:%M:%S"); }, fmt::format("rejects per {:.0f} s", bucket)) +
         "<div>" + legend + "</div>";
}

// A histogram of `values`, 40 bins over [lo, hi]; `mark` draws a threshold.
std::string histogram(const std::vector<double>& values, double lo, double hi, const std::string& xlabel,
                      std::optional<std::pair<double, std::string>> mark, const char* fill) {
  constexpr int kBins = 40;
  std::vector<int> bins(kBins, 0);
  for (double v : values) ++bins[static_cast<std::size_t>(std::clamp(static_cast<int>((v - lo) / (hi - lo) * kBins), 0, kBins - 1))];
  Svg svg;
  svg.x0 = lo;
  svg.x1 = hi;
  svg.y1 = std::max(1, *std::max_element(bins.begin(), bins.end()));
  for (int i = 0; i < kBins; ++i) svg.rect(lo + (hi - lo) * i / kBins, lo + (hi - lo) * (i + 1) / kBins, 0, bins[static_cast<std::size_t>(i)], fill);
  if (mark) svg.vline(mark->first, "#111", mark->second);
  return svg.done([](double x) { return fmt::format("{:.2f}", x); }, xlabel);
}

std::string table(const std::vector<services::CounterRow>& rows, const char* key) {
  std::string t = fmt::format("<table><tr><th>{}</th><th>judged</th><th>accepted</th><th>rejected</th><th>reject %</th></tr>", key);
  for (const auto& r : rows)
    t += fmt::format("<tr><td class='k'>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>", esc(r.key), r.parts, r.accepted,
                     r.rejected, r.parts ? fmt::format("{:.1f}", 100.0 * static_cast<double>(r.rejected) / static_cast<double>(r.parts)) : "-");
  return t + "</table>";
}

struct ReportOptions {
  std::string line_file, db, recipes_dir, from, to, shift, out = "report.html";
};

std::string render(const services::RecordsView& records, const services::TimeRange& range, double from, double to,
                   const std::map<std::string, double>& thresholds, const std::string& title) {
  services::EventSearch q;
  q.range = range;
  q.limit = 10'000'000;
  std::vector<EventRow> rows = records.search(q);
  std::reverse(rows.begin(), rows.end());  // oldest first
  std::string html = fmt::format(
      "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{0}</title><style>"
      "body{{font-family:sans-serif;margin:1.5em;max-width:60em}} table{{border-collapse:collapse;margin:.4em 0 1em}}"
      "td,th{{border:1px solid #bbb;padding:.2em .6em;text-align:right}} td.k{{text-align:left}} .note{{color:#666}}"
      "h2{{border-bottom:1px solid #999;margin-top:1.5em}} @media print{{h2{{break-before:auto}}}}</style></head><body>"
      "<h1>{0}</h1><p>{1} to {2} &middot; {3} verdicts</p>", esc(title), local_time(from), local_time(to), rows.size());
  html += "<h2>Counters</h2><div style='display:flex;gap:2em;flex-wrap:wrap'>" +
          table(records.counters(services::Grouping::shift, range), "shift") +
          table(records.counters(services::Grouping::recipe, range), "recipe") +
          table(records.counters(services::Grouping::reason, range), "reason") + "</div>";
  html += "<h2>Rejects by reason over time</h2>" + rejects_over_time(rows, from, to);
  html += "<h2>Scores per recipe</h2>";
  std::map<std::string, std::vector<double>> scores;
  for (const EventRow& e : rows) scores[e.recipe].push_back(e.score);
  for (const auto& [recipe, v] : scores) {
    const auto t = thresholds.find(recipe);
    const double lo = std::min(0.0, *std::min_element(v.begin(), v.end()));
    html += "<h3>" + esc(recipe) + fmt::format(" ({} parts)</h3>", v.size()) +
            histogram(v, lo, 1.0, "score", t != thresholds.end() ? std::optional(std::pair{t->second, fmt::format("min_score {:.2f}", t->second)}) : std::nullopt,
                      "#2563eb");
    if (t == thresholds.end()) html += note("Recipe " + recipe + " not in the recipe library: no threshold drawn.");
  }
  std::vector<double> errors, times;
  for (const EventRow& e : rows) {
    if (e.reject_error_mm) errors.push_back(*e.reject_error_mm);
    if (e.processing_ms) times.push_back(*e.processing_ms);
  }
  html += "<h2>Reject position error</h2>";
  html += errors.empty() ? note("These records keep no strike positions (the records keep when the pulse fired, not where it struck).")
                         : histogram(errors, std::min(-2.0, *std::min_element(errors.begin(), errors.end())),
                                     std::max(2.0, *std::max_element(errors.begin(), errors.end())), "mm (+: the arm struck late)",
                                     std::pair{0.0, std::string("on the edge")}, "#dc2626");
  html += "<h2>Frame processing time</h2>";
  html += times.empty() ? note("These records keep no processing times (the records keep when the pulse fired, not where it struck).")
                        : histogram(times, 0, std::max(1.0, *std::max_element(times.begin(), times.end())), "ms per judged part",
                                    std::nullopt, "#059669");
  html += "<h2>Changes</h2><table><tr><th>time</th><th>who</th><th>what</th><th>outcome</th></tr>";
  for (const auto& c : records.changes(200)) {
    if (c.time_unix_s < from || c.time_unix_s >= to) continue;
    html += fmt::format("<tr><td class='k'>{}</td><td class='k'>{}</td><td class='k'>{}</td><td class='k'>{}</td></tr>",
                        local_time(c.time_unix_s), esc(c.who), esc(c.what), esc(c.detail));
  }
  return html + "</table></body></html>\n";
}

void run_report(const ReportOptions& o) {
  LineConfig line;
  if (!o.line_file.empty()) {
    auto loaded = load_line_file(o.line_file);
    if (!loaded) throw std::runtime_error(loaded.error().message());
    line = loaded.value();
  }
  const std::filesystem::path db = o.db.empty() ? line.records.db : std::filesystem::path(o.db);
  if (db.empty()) throw std::runtime_error("report: --db FILE (or a line file with records.db) is needed");
  if (!std::filesystem::exists(db)) throw std::runtime_error("report: " + db.string() + ": no such records");
  services::RecordsConfig rc = line.records;
  rc.db = db;
  const services::RecordsView records(db, services::pictures_folder_of(rc));
  const auto starts = services::shift_starts_min(line.records.shifts);
  if (!starts) throw std::runtime_error("report: records.shifts: expected local times HH:MM, ascending");
  services::TimeRange range;
  std::string title = "Run report";
  const double now = static_cast<double>(std::time(nullptr));
  if (!o.shift.empty()) {
    if (o.shift != "current" && o.shift != "previous") throw std::runtime_error("--shift: expected current or previous");
    // The records name a shift by its local start ("2024-05-01 06:00").
    const auto start_of = [&](double t) {
      const std::string label = services::shift_of(static_cast<std::int64_t>(t * 1e9), *starts);
      return std::pair{label, services::shift_start_unix_s(label).value_or(t)};
    };
    const auto cur = start_of(now);
    const auto shift = o.shift == "current" ? cur : start_of(cur.second - 1);
    range.from_unix_s = shift.second;
    range.to_unix_s = o.shift == "current" ? now + 1 : cur.second;
    title = "Shift report: " + shift.first;
  }
  if (!o.from.empty()) range.from_unix_s = parse_time(o.from, "--from");
  if (!o.to.empty()) range.to_unix_s = parse_time(o.to, "--to");
  // An open range spans the records.
  services::EventSearch all;
  all.range = range;
  all.limit = 10'000'000;
  const auto rows = records.search(all);
  const double from = range.from_unix_s.value_or(rows.empty() ? now : rows.back().time_unix_s);
  const double to = range.to_unix_s.value_or(rows.empty() ? now : rows.front().time_unix_s + 1);
  std::map<std::string, double> thresholds;
  const std::filesystem::path library = o.recipes_dir.empty() ? line.recipe_library : std::filesystem::path(o.recipes_dir);
  for (const auto& e : recipes::RecipeLibrary(library).list())
    if (e.recipe) thresholds[e.recipe->name] = e.recipe->min_score;
  std::ofstream out(o.out);
  out << render(records, range, from, to, thresholds, title + " — " + line.name);
  if (!out) throw std::runtime_error("report: cannot write " + o.out);
  std::fprintf(stderr, "report: %zu verdicts -> %s\n", rows.size(), o.out.c_str());
}

}  // namespace

void add_report_command(CLI::App& cli) {
  auto o = std::make_shared<ReportOptions>();
  auto* cmd = cli.add_subcommand("report", "A run or a shift from the records as one HTML page with plots.");
  cmd->add_option("--line", o->line_file, "The line file (its records.db, recipe library and shifts)");
  cmd->add_option("--db", o->db, "The records (SQLite event store); over the line file's");
  cmd->add_option("--recipes", o->recipes_dir, "The recipe library (each recipe's min_score is drawn)");
  cmd->add_option("--from", o->from, "From: unix seconds or YYYY-MM-DDTHH:MM[:SS] (local)");
  cmd->add_option("--to", o->to, "To (excluded)");
  cmd->add_option("--shift", o->shift, "current or previous: the shift's span (the line file's hmi.shifts)");
  cmd->add_option("-o,--out", o->out, "The page to write")->capture_default_str();
  cmd->callback([o] { run_report(*o); });
}

}  // namespace cell::app
