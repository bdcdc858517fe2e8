#include "records_cli.hpp"

#include <time.h>

#include <cstdlib>
#include <regex>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

namespace cell::app::records_cli {
namespace {

constexpr std::int64_t kNsPerS = 1'000'000'000;

}  // namespace

std::int64_t parse_time_ns(const std::string& text, const std::string& option, std::int64_t now_ns) {
  if (text == "now") return now_ns;
  static const std::regex relative(R"(^-(\d+)([smhd])$)");
  static const std::regex absolute(R"(^(\d{4})-(\d{2})-(\d{2})(?:[ T](\d{2}):(\d{2})(?::(\d{2}))?)?(Z?)$)");
  std::smatch m;
  if (std::regex_match(text, m, relative)) {
    const std::int64_t n = std::stoll(m[1]);
    const std::int64_t unit = m[2] == "s" ? 1 : m[2] == "m" ? 60 : m[2] == "h" ? 3600 : 86400;
    return now_ns - n * unit * kNsPerS;
  }
  if (!std::regex_match(text, m, absolute))
    throw CLI::ValidationError(option, "'" + text + "': expected YYYY-MM-DD[ HH:MM[:SS]] (local; Z for UTC), now, or -N{s,m,h,d}");
  std::tm t{};
  t.tm_year = std::stoi(m[1]) - 1900;
  t.tm_mon = std::stoi(m[2]) - 1;
  t.tm_mday = std::stoi(m[3]);
  t.tm_hour = m[4].matched ? std::stoi(m[4]) : 0;
  t.tm_min = m[5].matched ? std::stoi(m[5]) : 0;
  t.tm_sec = m[6].matched ? std::stoi(m[6]) : 0;
  t.tm_isdst = -1;
  if (t.tm_mon > 11 || t.tm_mday < 1 || t.tm_mday > 31 || t.tm_hour > 23 || t.tm_min > 59 || t.tm_sec > 60)
    throw CLI::ValidationError(option, "'" + text + "': not a date and time");
  const time_t s = m[7].length() > 0 ? timegm(&t) : mktime(&t);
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
