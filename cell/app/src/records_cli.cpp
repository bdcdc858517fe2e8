#include "records_cli.hpp"

#include <time.h>

#include <cctype>
#include <cstdlib>
#include <optional>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

namespace cell::app::records_cli {
namespace {

constexpr std::int64_t kNsPerS = 1'000'000'000;

}  // namespace

namespace {

// The number written by text[pos, pos + n), all digits, or nullopt.
std::optional<int> digits_at(const std::string& text, std::size_t pos, std::size_t n) {
  if (n == 0 || pos + n > text.size()) return std::nullopt;
  int v = 0;
  for (std::size_t i = pos; i < pos + n; ++i) {
    if (!std::isdigit(static_cast<unsigned char>(text[i]))) return std::nullopt;
    v = v * 10 + (text[i] - '0');
  }
  return v;
}

// -N{s,m,h,d}: seconds back from now, or nullopt.
std::optional<std::int64_t> relative_s(const std::string& text) {
  if (text.size() < 3 || text.size() > 12 || text[0] != '-') return std::nullopt;
  const char unit = text.back();
  const std::int64_t per = unit == 's' ? 1 : unit == 'm' ? 60 : unit == 'h' ? 3600 : unit == 'd' ? 86400 : 0;
  const auto n = digits_at(text, 1, text.size() - 2);
  if (per == 0 || !n) return std::nullopt;
  return *n * per;
}

// YYYY-MM-DD[( |T)HH:MM[:SS]][Z], or nullopt. Hand-parsed: a few fixed fields need no regex.
std::optional<std::tm> absolute_tm(const std::string& text, bool& utc) {
  std::string t = text;
  utc = !t.empty() && t.back() == 'Z';
  if (utc) t.pop_back();
  if (t.size() != 10 && t.size() != 16 && t.size() != 19) return std::nullopt;
  if (t[4] != '-' || t[7] != '-') return std::nullopt;
  const auto year = digits_at(t, 0, 4), month = digits_at(t, 5, 2), day = digits_at(t, 8, 2);
  if (!year || !month || !day) return std::nullopt;
  std::tm tm{};
  tm.tm_year = *year - 1900;
  tm.tm_mon = *month - 1;
  tm.tm_mday = *day;
  if (t.size() >= 16) {
    if ((t[10] != ' ' && t[10] != 'T') || t[13] != ':') return std::nullopt;
    const auto hour = digits_at(t, 11, 2), minute = digits_at(t, 14, 2);
    if (!hour || !minute) return std::nullopt;
    tm.tm_hour = *hour;
    tm.tm_min = *minute;
  }
  if (t.size() == 19) {
    const auto second = digits_at(t, 17, 2);
    if (t[16] != ':' || !second) return std::nullopt;
    tm.tm_sec = *second;
  }
  tm.tm_isdst = -1;
  return tm;
}

}  // namespace

std::int64_t parse_time_ns(const std::string& text, const std::string& option, std::int64_t now_ns) {
  if (text == "now") return now_ns;
  if (const auto back = relative_s(text)) return now_ns - *back * kNsPerS;
  bool utc = false;
  std::optional<std::tm> t = absolute_tm(text, utc);
  if (!t)
    throw CLI::ValidationError(option, "'" + text + "': expected YYYY-MM-DD[ HH:MM[:SS]] (local; Z for UTC), now, or -N{s,m,h,d}");
  if (t->tm_mon < 0 || t->tm_mon > 11 || t->tm_mday < 1 || t->tm_mday > 31 || t->tm_hour > 23 || t->tm_min > 59 ||
      t->tm_sec > 60)
    throw CLI::ValidationError(option, "'" + text + "': not a date and time");
  const time_t s = utc ? timegm(&*t) : mktime(&*t);
  return static_cast<std::int64_t>(s) * kNsPerS;
}

std::string local_time(std::int64_t unix_ns) {
  std::int64_t s = unix_ns / kNsPerS, ns = unix_ns % kNsPerS;
  if (ns < 0) ns += kNsPerS, --s;
  const time_t t = static_cast<time_t>(s);
  std::tm tm{};
  localtime_r(&t, &tm);
  return fmt::format("{:04}-{:02}-{:02} {:02}:{:02}:{:02}.{:03}", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday,
                     tm.tm_hour, tm.tm_min, tm.tm_sec, ns / 1'000'000);
}

std::string reject_outcome(const services::PartRecord& p) {
  if (p.event.verdict.accept) return "";
  if (!p.event.reject_scheduled) return "too_late";
  if (!p.fired_s) return "pending";
  if (p.fire_ok && !*p.fire_ok) return "refused";
  if (!p.confirmed) return "fired";
  return *p.confirmed ? "confirmed" : "unconfirmed";
}

nlohmann::json part_json(const services::PartRecord& p) {
  const line::PartEvent& e = p.event;
  nlohmann::json defects = nlohmann::json::array();
  for (const auto& d : p.defects)
    defects.push_back({{"x_px", d.box.x}, {"y_px", d.box.y}, {"width_px", d.box.width}, {"height_px", d.box.height},
                       {"area_mm2", d.area_mm2}});
  nlohmann::json j{{"record", p.seq},
                   {"time", local_time(p.time_ns)},
                   {"time_ns", p.time_ns},
                   {"shift", p.shift},
                   {"run", p.run},
                   {"batch", p.batch},
                   {"seq", e.sequence},
                   {"part_id", e.part_id},
                   {"recipe", p.recipe},
                   {"recipe_number", p.recipe_number},
                   {"recipe_version", p.recipe_version},
                   {"method", p.method},
                   {"verdict", e.verdict.accept ? "accept" : "reject"},
                   {"reason", line::to_string(e.verdict.reason)},
                   {"score", e.score},
                   {"angle_deg", e.angle_deg},
                   {"x_mm", e.x_mm},
                   {"y_mm", e.y_mm},
                   {"size_along_mm", e.size_along_mm},
                   {"size_across_mm", e.size_across_mm},
                   {"defects", e.defect_count},
                   {"defect_area_mm2", e.defect_area_mm2},
                   {"defect_boxes", defects},
                   {"capture_time_s", plc_io::s_from_ns(e.capture_time)},
                   {"belt_travel_mm", e.travel_at_capture_mm},
                   {"belt_u_mm", e.belt_u_mm},
                   {"lead_u_mm", e.lead_u_mm},
                   {"processing_ms", e.processing_ms},
                   {"reject_scheduled", e.reject_scheduled},
                   {"reject", reject_outcome(p)},
                   {"picture", p.picture},
                   {"clip", p.clip}};
  j["outline_px"] = p.outline ? nlohmann::json{p.outline->x, p.outline->y, p.outline->width, p.outline->height}
                              : nlohmann::json(nullptr);
  j["fired_s"] = p.fired_s ? nlohmann::json(*p.fired_s) : nlohmann::json(nullptr);
  j["confirmed"] = p.confirmed ? nlohmann::json(*p.confirmed) : nlohmann::json(nullptr);
  j["confirmed_s"] = p.confirmed_s ? nlohmann::json(*p.confirmed_s) : nlohmann::json(nullptr);
  return j;
}

std::vector<std::string> part_csv_header() {
  return {"record", "time", "shift", "recipe", "recipe_version", "method", "verdict", "reason", "score", "angle_deg",
          "size_along_mm", "size_across_mm", "defects", "defect_area_mm2", "belt_u_mm", "reject", "picture", "clip"};
}

std::vector<std::string> part_csv_row(const services::PartRecord& p) {
  const line::PartEvent& e = p.event;
  return {std::to_string(p.seq), local_time(p.time_ns), p.shift, p.recipe, p.recipe_version, p.method,
          e.verdict.accept ? "accept" : "reject", line::to_string(e.verdict.reason), fmt::format("{:.4f}", e.score),
          fmt::format("{:.2f}", e.angle_deg), fmt::format("{:.2f}", e.size_along_mm),
          fmt::format("{:.2f}", e.size_across_mm), std::to_string(e.defect_count),
          fmt::format("{:.2f}", e.defect_area_mm2), fmt::format("{:.2f}", e.belt_u_mm), reject_outcome(p), p.picture,
          p.clip};
}

std::string csv_line(const std::vector<std::string>& fields) {
  std::string out;
  for (std::size_t i = 0; i < fields.size(); ++i) {
    const std::string& f = fields[i];
    if (i) out += ',';
    if (f.find_first_of(",\"\n") == std::string::npos) {
      out += f;
      continue;
    }
    out += '"';
    for (const char c : f) out += c == '"' ? std::string("\"\"") : std::string(1, c);
    out += '"';
  }
  return out;
}

services::EventStore open_for_reading(const std::string& db) {
  try {
    return services::EventStore(db, services::EventStore::Access::read_only);
  } catch (const services::EventStoreError& e) {
    throw CLI::ValidationError("--db", e.what());
  }
}

}  // namespace cell::app::records_cli
