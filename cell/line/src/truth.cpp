#include "cell/line/truth.hpp"

#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

namespace cell::line {
namespace {

using safe_input::InputError;

constexpr const char* kFormat = "cell-truth";
constexpr int kVersion = 1;
constexpr std::uintmax_t kMaxFileBytes = 64ull * 1024 * 1024;  // a million parts fit
constexpr double kUnknownLengthJoinMm = 10.0;

InputError error(const std::filesystem::path& file, const std::string& key, std::string expected, std::string got) {
  return InputError{file, key, 0, std::move(expected), std::move(got)};
}

std::string describe(const nlohmann::json& j) {
  if (j.is_null()) return "nothing";
  std::string s = j.dump();
  return s.size() > 40 ? s.substr(0, 37) + "..." : s;
}

std::optional<InputError> read_number(const std::filesystem::path& file, const nlohmann::json& part,
                                      const std::string& key, const std::string& at, bool required, double lo,
                                      double hi, double& out) {
  if (!part.contains(key)) {
    if (!required) return std::nullopt;
    return error(file, at + key, fmt::format("a number in [{:g}, {:g}]", lo, hi), "nothing");
  }
  const auto& v = part[key];
  if (!v.is_number() || !std::isfinite(v.get<double>()) || v.get<double>() < lo || v.get<double>() > hi)
    return error(file, at + key, fmt::format("a finite number in [{:g}, {:g}]", lo, hi), describe(v));
  out = v.get<double>();
  return std::nullopt;
}

std::optional<InputError> read_part(const std::filesystem::path& file, const nlohmann::json& j, std::size_t i,
                                    KnownPart& p) {
  const std::string at = "parts[" + std::to_string(i) + "].";
  if (!j.is_object()) return error(file, at.substr(0, at.size() - 1), "an object", describe(j));
  for (const auto& [key, value] : j.items()) {
    if (key != "u_mm" && key != "y_mm" && key != "length_mm" && key != "good" && key != "label")
      return error(file, at + key, "one of u_mm, y_mm, length_mm, good, label", "an unknown key");
  }
  p.index = i;
  if (auto e = read_number(file, j, "u_mm", at, true, -1e12, 1e12, p.u_mm)) return e;
  if (auto e = read_number(file, j, "y_mm", at, true, -1e6, 1e6, p.y_mm)) return e;
  if (auto e = read_number(file, j, "length_mm", at, false, 0, 1e5, p.length_mm)) return e;
  if (!j.contains("good") || !j["good"].is_boolean()) return error(file, at + "good", "true or false", describe(j.value("good", nlohmann::json())));
  p.good = j["good"].get<bool>();
  if (j.contains("label")) {
    if (!j["label"].is_string() || j["label"].get<std::string>().size() > 200)
      return error(file, at + "label", "a string of at most 200 characters", describe(j["label"]));
    p.label = j["label"].get<std::string>();
  }
  return std::nullopt;
}

}  // namespace

safe_input::Expected<Truth, InputError> load_truth(const std::filesystem::path& file) {
  std::error_code ec;
  const auto size = std::filesystem::file_size(file, ec);
  if (ec || !std::filesystem::is_regular_file(file)) return error(file, "", "a readable truth file (JSON)", "no such file");
  if (size > kMaxFileBytes) return error(file, "", "at most 64 MiB", std::to_string(size) + " bytes");
  std::ifstream in(file, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  const nlohmann::json j = nlohmann::json::parse(text.str(), nullptr, false);
  if (j.is_discarded()) return error(file, "", "a JSON document (docs/truth.md)", "text that does not parse as JSON");
  if (!j.is_object()) return error(file, "", "a JSON object", describe(j));
  for (const auto& [key, value] : j.items()) {
    if (key != "format" && key != "version" && key != "parts")
      return error(file, key, "one of format, version, parts", "an unknown key");
  }
  if (j.value("format", std::string()) != kFormat) return error(file, "format", "\"cell-truth\"", describe(j.value("format", nlohmann::json())));
  if (!j.contains("version") || !j["version"].is_number_integer() || j["version"].get<int>() != kVersion)
    return error(file, "version", "1", describe(j.value("version", nlohmann::json())));
  if (!j.contains("parts") || !j["parts"].is_array()) return error(file, "parts", "an array of parts", describe(j.value("parts", nlohmann::json())));
  Truth t;
  t.parts.resize(j["parts"].size());
  for (std::size_t i = 0; i < t.parts.size(); ++i)
    if (auto e = read_part(file, j["parts"][i], i, t.parts[i])) return *e;
  return t;
}

void save_truth(const Truth& truth, const std::filesystem::path& file) {
  nlohmann::json parts = nlohmann::json::array();
  for (const KnownPart& p : truth.parts) {
    nlohmann::json j = {{"u_mm", p.u_mm}, {"y_mm", p.y_mm}, {"good", p.good}};
    if (p.length_mm > 0) j["length_mm"] = p.length_mm;
    if (!p.label.empty()) j["label"] = p.label;
    parts.push_back(std::move(j));
  }
  const nlohmann::json doc = {{"format", kFormat}, {"version", kVersion}, {"parts", parts}};
  std::ofstream out(file, std::ios::trunc);
  out << doc.dump(1) << '\n';
  if (!out.flush()) throw std::runtime_error(file.string() + ": cannot write the truth file");
}

TruthScore score_against(const Truth& truth, const std::vector<PartEvent>& events, const PlaceOf& place,
                         std::vector<JoinedVerdict>* joined) {
  TruthScore t;
  t.parts_on_belt = truth.parts.size();
  for (const KnownPart& p : truth.parts) t.defective_on_belt += p.good ? 0 : 1;
  std::set<std::uint64_t> judged;
  for (const PartEvent& e : events) {
    const double u = place ? place(e) : e.belt_u_mm;
    const KnownPart* best = nullptr;
    double best_d = 1e300;
    for (const KnownPart& p : truth.parts) {
      const double d = std::hypot(p.u_mm - u, p.y_mm - e.y_mm);
      if (d < best_d) best_d = d, best = &p;
    }
    if (best && best_d > (best->length_mm > 0 ? best->length_mm / 2.0 : kUnknownLengthJoinMm)) best = nullptr;
    if (joined) joined->push_back({e, best ? std::optional(*best) : std::nullopt});
    if (!best) {
      // A verdict about nothing known counts against the cell as a false reject if it rejected.
      if (!e.verdict.accept) ++t.false_rejects;
      continue;
    }
    if (!judged.insert(best->index).second) {
      ++t.duplicate_verdicts;
      continue;
    }
    if (!best->good) {
      e.verdict.accept ? ++t.escapes : ++t.correct_rejects;
    } else {
      e.verdict.accept ? ++t.correct_accepts : ++t.false_rejects;
    }
  }
  t.never_judged = t.parts_on_belt - judged.size();
  return t;
}

}  // namespace cell::line
