#include "cell/camera/sidecar.hpp"

#include <cmath>
#include <fstream>
#include <stdexcept>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

namespace cell::camera {

namespace {

constexpr const char* kKeys[] = {"index", "sequence", "exposure_ns", "belt_travel_mm"};

[[noreturn]] void fail(const std::string& path, std::size_t line, const std::string& what) {
  throw std::invalid_argument(fmt::format("{}:{}: {}", path, line, what));
}

std::uint64_t unsigned_key(const nlohmann::json& j, const char* key, const std::string& path,
                           std::size_t line) {
  const auto it = j.find(key);
  if (it == j.end()) fail(path, line, fmt::format("{}: missing", key));
  if (!it->is_number_unsigned())
    fail(path, line, fmt::format("{}: expected an integer >= 0, got {}", key, it->dump()));
  return it->get<std::uint64_t>();
}

SidecarRecord parse_line(const std::string& text, const std::string& path, std::size_t line) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    fail(path, line, fmt::format("not JSON ({})", e.what()));
  }
  if (!j.is_object()) fail(path, line, "expected one JSON object per line");
  for (const auto& item : j.items()) {
    bool known = false;
    for (const char* k : kKeys) known = known || item.key() == k;
    if (!known) fail(path, line, fmt::format("{}: unknown key", item.key()));
  }
  SidecarRecord r;
  r.index = unsigned_key(j, "index", path, line);
  r.sequence = unsigned_key(j, "sequence", path, line);
  const std::uint64_t exposure = unsigned_key(j, "exposure_ns", path, line);
  if (exposure > static_cast<std::uint64_t>(INT64_MAX)) fail(path, line, "exposure_ns: too large");
  r.exposure_ns = static_cast<plc_io::TimeNs>(exposure);
  if (const auto it = j.find("belt_travel_mm"); it != j.end()) {
    if (!it->is_number() || !std::isfinite(it->get<double>()))
      fail(path, line, fmt::format("belt_travel_mm: expected a finite number, got {}", it->dump()));
    r.belt_travel_mm = it->get<double>();
  }
  return r;
}

void check_order(const SidecarRecord& r, const SidecarRecord* previous, const std::string& path,
                 std::size_t line) {
  const std::uint64_t want_index = previous ? previous->index + 1 : 0;
  if (r.index != want_index)
    fail(path, line, fmt::format("index: expected {}, got {}", want_index, r.index));
  if (!previous) return;
  if (r.exposure_ns <= previous->exposure_ns)
    fail(path, line, fmt::format("exposure_ns: expected more than the previous line's {}, got {}",
                                 previous->exposure_ns, r.exposure_ns));
  if (r.sequence <= previous->sequence)
    fail(path, line, fmt::format("sequence: expected more than the previous line's {}, got {}",
                                 previous->sequence, r.sequence));
  if (r.belt_travel_mm.has_value() != previous->belt_travel_mm.has_value())
    fail(path, line, "belt_travel_mm: given on some lines and not on others");
}

}  // namespace

std::string format_sidecar_line(const SidecarRecord& record) {
  nlohmann::json j;
  j["index"] = record.index;
  j["sequence"] = record.sequence;
  j["exposure_ns"] = record.exposure_ns;
  // nlohmann writes the shortest text that reads back as the same double.
  if (record.belt_travel_mm) j["belt_travel_mm"] = *record.belt_travel_mm;
  return j.dump();
}

std::vector<SidecarRecord> read_sidecar(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument(fmt::format("{}: cannot open the sidecar", path));
  std::vector<SidecarRecord> records;
  std::string text;
  for (std::size_t line = 1; std::getline(in, text); ++line) {
    if (text.empty()) continue;
    SidecarRecord r = parse_line(text, path, line);
    check_order(r, records.empty() ? nullptr : &records.back(), path, line);
    records.push_back(r);
  }
  if (records.empty()) throw std::invalid_argument(fmt::format("{}: the sidecar has no frames", path));
  return records;
}

}  // namespace cell::camera
