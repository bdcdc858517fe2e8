// `cell run --io FILE`: the field-I/O file, read through the guarded YAML reader and validated
// once into FieldIoConfig. Every key is declared once below with its section, the kinds it
// belongs to, its type and range; anything else is refused with the file, key and line.
#include <algorithm>
#include <cstdio>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "cell/app/field_io.hpp"
#include "safe_input/yaml.hpp"

namespace cell::app {

// The line, as the commands and the composition root speak of it.
using namespace cell::line;
namespace {

using safe_input::Entry;
using safe_input::InputError;
using safe_input::Kind;

enum class Type { number, integer, boolean, text };

struct Key {
  const char* section;
  const char* name;
  std::vector<std::string> kinds;  // the section's `type` values it belongs to; empty = all
  Type type;
  double lo, hi;
  std::function<void(FieldIoConfig&, const Entry&)> set;
};

double num(const Entry& e) { return *safe_input::to_double(e); }
std::int64_t integer(const Entry& e) { return *safe_input::to_int(e); }
bool flag(const Entry& e) { return *safe_input::to_bool(e); }
plc_io::TimeNs ms(const Entry& e) { return plc_io::ns_from_ms(num(e)); }
template <class T> T as(const Entry& e) { return static_cast<T>(integer(e)); }

constexpr const char* kReject = "reject_output";
constexpr const char* kConfirm = "confirm_input";
constexpr const char* kEncoder = "encoder";

// The link keys a Modbus device's section shares (host, port, unit, timeouts).
void add_link_keys(std::vector<Key>& keys, const char* section, const std::string& kind,
                   const std::function<plc_io::ModbusLinkConfig&(FieldIoConfig&)>& link) {
  keys.push_back({section, "host", {kind}, Type::text, 1, 253, [link](FieldIoConfig& c, const Entry& e) { link(c).host = e.text; }});
  keys.push_back({section, "port", {kind}, Type::integer, 1, 65535, [link](FieldIoConfig& c, const Entry& e) { link(c).port = as<std::uint16_t>(e); }});
  keys.push_back({section, "unit", {kind}, Type::integer, 0, 255, [link](FieldIoConfig& c, const Entry& e) { link(c).unit_id = as<std::uint8_t>(e); }});
  keys.push_back({section, "response_timeout_ms", {kind}, Type::number, 1, 10000,
                  [link](FieldIoConfig& c, const Entry& e) { link(c).response_timeout_ns = ms(e); }});
  keys.push_back({section, "reconnect_interval_ms", {kind}, Type::number, 0, 60000,
                  [link](FieldIoConfig& c, const Entry& e) { link(c).reconnect_interval_ns = ms(e); }});
}

std::vector<Key> declare_keys() {
  std::vector<Key> k;
  // reject_output: sim | gpio | modbus_coil
  k.push_back({kReject, "pulse_ms", {}, Type::number, 1, 1000, [](FieldIoConfig& c, const Entry& e) { c.pulse_ms = num(e); }});
  k.push_back({kReject, "chip", {"gpio"}, Type::text, 1, 64, [](FieldIoConfig& c, const Entry& e) { c.reject_gpio.chip = e.text; }});
  k.push_back({kReject, "line", {"gpio"}, Type::integer, 0, 4095, [](FieldIoConfig& c, const Entry& e) { c.reject_gpio.line = as<unsigned>(e); }});
  k.push_back({kReject, "active_low", {"gpio"}, Type::boolean, 0, 0, [](FieldIoConfig& c, const Entry& e) { c.reject_gpio.active_low = flag(e); }});
  add_link_keys(k, kReject, "modbus_coil", [](FieldIoConfig& c) -> plc_io::ModbusLinkConfig& { return c.reject_coil.link; });
  k.push_back({kReject, "address", {"modbus_coil"}, Type::integer, 0, 65535, [](FieldIoConfig& c, const Entry& e) { c.reject_coil.coil = as<std::uint16_t>(e); }});
  k.push_back({kReject, "active_value", {"modbus_coil"}, Type::boolean, 0, 0, [](FieldIoConfig& c, const Entry& e) { c.reject_coil.active_value = flag(e); }});
  // confirm_input: sim | gpio | modbus_input | none
  k.push_back({kConfirm, "window_ms", {"sim", "gpio", "modbus_input"}, Type::number, 1, 10000,
               [](FieldIoConfig& c, const Entry& e) { c.confirm_window_ms = num(e); }});
  k.push_back({kConfirm, "chip", {"gpio"}, Type::text, 1, 64, [](FieldIoConfig& c, const Entry& e) { c.confirm_gpio.chip = e.text; }});
  k.push_back({kConfirm, "line", {"gpio"}, Type::integer, 0, 4095, [](FieldIoConfig& c, const Entry& e) { c.confirm_gpio.line = as<unsigned>(e); }});
  k.push_back({kConfirm, "active_low", {"gpio"}, Type::boolean, 0, 0, [](FieldIoConfig& c, const Entry& e) { c.confirm_gpio.active_low = flag(e); }});
  add_link_keys(k, kConfirm, "modbus_input", [](FieldIoConfig& c) -> plc_io::ModbusLinkConfig& { return c.confirm_modbus.link; });
  k.push_back({kConfirm, "address", {"modbus_input"}, Type::integer, 0, 65535, [](FieldIoConfig& c, const Entry& e) { c.confirm_modbus.address = as<std::uint16_t>(e); }});
  k.push_back({kConfirm, "active_value", {"modbus_input"}, Type::boolean, 0, 0, [](FieldIoConfig& c, const Entry& e) { c.confirm_modbus.active_value = flag(e); }});
  // encoder: sim | quadrature | modbus_counter | configured_speed
  k.push_back({kEncoder, "chip", {"quadrature"}, Type::text, 1, 64, [](FieldIoConfig& c, const Entry& e) { c.quadrature.chip = e.text; }});
  k.push_back({kEncoder, "line_a", {"quadrature"}, Type::integer, 0, 4095, [](FieldIoConfig& c, const Entry& e) { c.quadrature.line_a = as<unsigned>(e); }});
  k.push_back({kEncoder, "line_b", {"quadrature"}, Type::integer, 0, 4095, [](FieldIoConfig& c, const Entry& e) { c.quadrature.line_b = as<unsigned>(e); }});
  k.push_back({kEncoder, "mm_per_count", {"quadrature", "modbus_counter"}, Type::number, 1e-6, 1000,
               [](FieldIoConfig& c, const Entry& e) { c.quadrature.mm_per_count = c.counter.mm_per_count = num(e); }});
  k.push_back({kEncoder, "speed_window_ms", {"quadrature", "modbus_counter"}, Type::number, 1, 10000,
               [](FieldIoConfig& c, const Entry& e) { c.quadrature.speed_window_ns = c.counter.speed_window_ns = ms(e); }});
  add_link_keys(k, kEncoder, "modbus_counter", [](FieldIoConfig& c) -> plc_io::ModbusLinkConfig& { return c.counter.link; });
  k.push_back({kEncoder, "address", {"modbus_counter"}, Type::integer, 0, 65535, [](FieldIoConfig& c, const Entry& e) { c.counter.address = as<std::uint16_t>(e); }});
  k.push_back({kEncoder, "input_registers", {"modbus_counter"}, Type::boolean, 0, 0, [](FieldIoConfig& c, const Entry& e) { c.counter.input_registers = flag(e); }});
  k.push_back({kEncoder, "bits", {"modbus_counter"}, Type::integer, 16, 32, [](FieldIoConfig& c, const Entry& e) { c.counter.bits = as<unsigned>(e); }});
  k.push_back({kEncoder, "low_word_first", {"modbus_counter"}, Type::boolean, 0, 0, [](FieldIoConfig& c, const Entry& e) {
                 c.counter.word_order = flag(e) ? plc_io::WordOrder::low_first : plc_io::WordOrder::high_first; }});
  k.push_back({kEncoder, "speed_mm_s", {"configured_speed"}, Type::number, 0, 10000, [](FieldIoConfig& c, const Entry& e) { c.configured_speed_mm_s = num(e); }});
  return k;
}

struct Section {
  const char* name;
  std::vector<std::string> kinds;
};

const std::vector<Section>& sections() {
  static const std::vector<Section> s{
      {kReject, {"sim", "gpio", "modbus_coil"}},
      {kConfirm, {"sim", "gpio", "modbus_input", "none"}},
      {kEncoder, {"sim", "quadrature", "modbus_counter", "configured_speed"}},
  };
  return s;
}

std::string joined(const std::vector<std::string>& v, const char* sep) {
  std::string out;
  for (const auto& x : v) out += (out.empty() ? "" : sep) + x;
  return out;
}

std::string range_text(double lo, double hi) {
  char b[80];
  std::snprintf(b, sizeof b, "[%g, %g]", lo, hi);
  return b;
}

std::string expectation(const Key& k) {
  switch (k.type) {
    case Type::number: return "a number in " + range_text(k.lo, k.hi);
    case Type::integer: return "an integer in " + range_text(k.lo, k.hi);
    case Type::boolean: return "true or false";
    case Type::text: return "a string of 1 to 64 characters";
  }
  return "";
}

bool valid(const Key& k, const Entry& e) {
  if (e.kind != Kind::scalar) return false;
  switch (k.type) {
    case Type::number: {
      const auto v = safe_input::to_double(e);
      return v && *v >= k.lo && *v <= k.hi;
    }
    case Type::integer: {
      const auto v = safe_input::to_int(e);
      return v && static_cast<double>(*v) >= k.lo && static_cast<double>(*v) <= k.hi;
    }
    case Type::boolean: return safe_input::to_bool(e).has_value();
    case Type::text: return !e.text.empty() && e.text.size() <= 64;
  }
  return false;
}

class Loader {
 public:
  Loader(std::filesystem::path file, const safe_input::Document& doc) : file_(std::move(file)), doc_(doc) {}

  std::optional<InputError> run(FieldIoConfig& out) {
    for (const Entry& e : doc_.entries)
      if (auto err = check_placement(e)) return err;
    for (const Section& s : sections())
      if (auto err = read_kind(s, out)) return err;
    static const std::vector<Key> keys = declare_keys();
    for (const Entry& e : doc_.entries)
      if (auto err = apply(keys, e, out)) return err;
    return check_devices(out);
  }

 private:
  InputError error(const std::string& key, int line, std::string expected, std::string got) const {
    return InputError{file_, key, line, std::move(expected), std::move(got)};
  }

  // Only the three sections at the top, each a mapping.
  std::optional<InputError> check_placement(const Entry& e) const {
    const auto dot = e.key.find('.');
    const std::string top = e.key.substr(0, dot);
    std::vector<std::string> names;
    for (const Section& s : sections()) names.emplace_back(s.name);
    if (std::find(names.begin(), names.end(), top) == names.end())
      return error(e.key, e.line, "one of the sections " + joined(names, ", "), "an unknown key");
    if (dot == std::string::npos && e.kind != Kind::mapping)
      return error(e.key, e.line, "a mapping with a `type` key", safe_input::describe(e));
    return std::nullopt;
  }

  std::optional<InputError> read_kind(const Section& s, FieldIoConfig& out) {
    const Entry* section = doc_.find(s.name);
    if (!section) return std::nullopt;  // absent: the simulator's twin
    const Entry* type = doc_.find(std::string(s.name) + ".type");
    const std::string expected = "one of " + joined(s.kinds, ", ");
    if (!type) return error(std::string(s.name) + ".type", section->line, expected, "nothing");
    const auto it = std::find(s.kinds.begin(), s.kinds.end(), type->text);
    if (type->kind != Kind::scalar || it == s.kinds.end())
      return error(type->key, type->line, expected, safe_input::describe(*type));
    kinds_[s.name] = type->text;
    const auto index = static_cast<int>(it - s.kinds.begin());
    if (s.name == std::string(kReject)) out.reject = static_cast<RejectOutputKind>(index);
    if (s.name == std::string(kConfirm)) out.confirm = static_cast<ConfirmInputKind>(index);
    if (s.name == std::string(kEncoder)) out.encoder = static_cast<EncoderKind>(index);
    return std::nullopt;
  }

  std::optional<InputError> apply(const std::vector<Key>& keys, const Entry& e, FieldIoConfig& out) const {
    const auto dot = e.key.find('.');
    if (dot == std::string::npos) return std::nullopt;
    const std::string section = e.key.substr(0, dot), name = e.key.substr(dot + 1);
    if (name == "type") return std::nullopt;
    const std::string kind = kinds_.at(section);
    std::vector<std::string> allowed{"type"};
    for (const Key& k : keys) {
      if (k.section != section) continue;
      const bool for_kind = k.kinds.empty() || std::find(k.kinds.begin(), k.kinds.end(), kind) != k.kinds.end();
      if (!for_kind) continue;
      allowed.emplace_back(k.name);
      if (k.name != name) continue;
      if (!valid(k, e)) return error(e.key, e.line, expectation(k), safe_input::describe(e));
      k.set(out, e);
      return std::nullopt;
    }
    return error(e.key, e.line, "a key of " + section + " type " + kind + ": " + joined(allowed, ", "),
                 "an unknown key");
  }

  // The devices' own checks (e.g. two encoder lines the same): "key: expected ..." -> the file's key.
  std::optional<InputError> check_devices(const FieldIoConfig& c) const {
    std::vector<std::pair<const char*, std::string>> checks;
    if (c.reject == RejectOutputKind::gpio) checks.emplace_back(kReject, plc_io::validate(c.reject_gpio));
    if (c.reject == RejectOutputKind::modbus_coil) checks.emplace_back(kReject, plc_io::validate(c.reject_coil));
    if (c.confirm == ConfirmInputKind::gpio) checks.emplace_back(kConfirm, plc_io::validate(c.confirm_gpio));
    if (c.confirm == ConfirmInputKind::modbus_input) checks.emplace_back(kConfirm, plc_io::validate(c.confirm_modbus));
    if (c.encoder == EncoderKind::quadrature) checks.emplace_back(kEncoder, plc_io::validate(c.quadrature));
    if (c.encoder == EncoderKind::modbus_counter) checks.emplace_back(kEncoder, plc_io::validate(c.counter));
    for (const auto& [section, why] : checks) {
      if (why.empty()) continue;
      const auto colon = why.find(':');
      const std::string key = std::string(section) + "." + why.substr(0, colon);
      const Entry* at = doc_.find(key);
      std::string expected = why.substr(colon + 1);
      if (expected.rfind(" expected ", 0) == 0) expected = expected.substr(10);
      return error(key, at ? at->line : 0, expected, at ? safe_input::describe(*at) : "the default");
    }
    return std::nullopt;
  }

  std::filesystem::path file_;
  const safe_input::Document& doc_;
  std::map<std::string, std::string> kinds_{{kReject, "sim"}, {kConfirm, "sim"}, {kEncoder, "sim"}};
};

}  // namespace

safe_input::Expected<FieldIoConfig, InputError> load_field_io(const std::filesystem::path& file) {
  auto parsed = safe_input::parse_file(file);
  if (const auto* e = std::get_if<safe_input::Error>(&parsed)) return InputError{file, e->key, e->line, e->expected, e->got};
  FieldIoConfig config;
  if (auto err = Loader(file, std::get<safe_input::Document>(parsed)).run(config)) return *err;
  return config;
}

void apply_field_io(const FieldIoConfig& io, LoopConfig& loop) {
  loop.reject.pulse_ms = io.pulse_ms;
  loop.confirm_window_ns = plc_io::ns_from_ms(io.confirm_window_ms);
}

}  // namespace cell::app
