#include "recipes/schema.hpp"

#include <array>
#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <sstream>

namespace recipes {
namespace {

// Shortest text that reads back as the same double ("0.7", not "0.69999999999999996").
std::string num(double v) {
  if (v == std::floor(v) && std::fabs(v) < 1e15) return std::to_string(static_cast<long long>(v));
  char buf[32];
  for (int prec = 1; prec <= 17; ++prec) {
    std::snprintf(buf, sizeof buf, "%.*g", prec, v);
    if (std::strtod(buf, nullptr) == v) break;
  }
  std::string s = buf;
  return s;
}
std::string integer(long long v) { return std::to_string(v); }
std::string boolean(bool b) { return b ? "true" : "false"; }

MatchMethod method_from(const std::string& s) {
  if (s == "l1") return MatchMethod::l1;
  if (s == "l2") return MatchMethod::l2;
  return MatchMethod::ncc;
}

#define NUM(field) [](Recipe& r, const KeyValue& v) { r.field = v.d; }, \
                   [](const Recipe& r) { return num(r.field); }
#define INT(field) [](Recipe& r, const KeyValue& v) { r.field = static_cast<int>(v.i); }, \
                   [](const Recipe& r) { return integer(r.field); }
#define BOOL(field) [](Recipe& r, const KeyValue& v) { r.field = v.b; }, \
                    [](const Recipe& r) { return boolean(r.field); }
#define TEXT(field) [](Recipe& r, const KeyValue& v) { r.field = v.s; }, \
                    [](const Recipe& r) { return std::string(r.field); }
#define FILE_(field) [](Recipe& r, const KeyValue& v) { r.field = v.s; }, \
                     [](const Recipe& r) { return r.field.filename().string(); }

// Groups must stay contiguous (to_yaml nests by the first part of the key).
const std::array kKeys{
    KeySpec{"schema_version", KeyType::integer, "", nullptr, 1, 1, nullptr,
            "Version of this format; this loader reads 1.", INT(schema_version)},
    KeySpec{"name", KeyType::text, "", nullptr, 1, 32, "a-z 0-9 _ -, starting with a letter or digit",
            "Product name; must equal the recipe folder's name.", TEXT(name)},
    KeySpec{"number", KeyType::integer, "", nullptr, 1, 65535, nullptr,
            "Product number the PLC selects; unique in a library.", INT(number)},
    KeySpec{"description", KeyType::text, "", "", 0, 200, "any text", "Free text for the operator.",
            TEXT(description)},
    KeySpec{"match.method", KeyType::choice, "", "ncc", 0, 0, "l1|l2|ncc",
            "Similarity: l1 (sum of absolute differences), l2 (squared), ncc (zero-mean normalised "
            "cross-correlation).",
            [](Recipe& r, const KeyValue& v) { r.method = method_from(v.s); },
            [](const Recipe& r) { return std::string(to_string(r.method)); }},
    KeySpec{"match.min_score", KeyType::number, "score", "0.7", 0, 1, nullptr,
            "Lowest similarity (1 = identical) that counts as the product.", NUM(min_score)},
    KeySpec{"match.angle_min_deg", KeyType::number, "deg", "-180", -180, 180, nullptr,
            "Rotation search range, lower end.", NUM(angle_min_deg)},
    KeySpec{"match.angle_max_deg", KeyType::number, "deg", "180", -180, 180, nullptr,
            "Rotation search range, upper end (>= angle_min_deg).", NUM(angle_max_deg)},
    KeySpec{"match.scale_min", KeyType::number, "ratio", "1", 0.5, 2, nullptr,
            "Scale search range, lower end (1 = taught size).", NUM(scale_min)},
    KeySpec{"match.scale_max", KeyType::number, "ratio", "1", 0.5, 2, nullptr,
            "Scale search range, upper end (>= scale_min).", NUM(scale_max)},
    KeySpec{"match.pyramid_levels", KeyType::integer, "levels", "0", 0, 6, nullptr,
            "Image pyramid levels for the coarse search; 0 = chosen from the template.",
            INT(pyramid_levels)},
    KeySpec{"match.light_normalized", KeyType::boolean, "", "false", 0, 0, nullptr,
            "l1/l2: each window's grey levels brought to the template's mean and spread before the "
            "sums (gain and offset normalised); false = the raw sums. ncc is normalised anyway.",
            BOOL(light_normalized)},
    KeySpec{"size.x_mm", KeyType::number, "mm", nullptr, 0.5, 1000, nullptr,
            "Expected part size along the belt.", NUM(size_x_mm)},
    KeySpec{"size.y_mm", KeyType::number, "mm", nullptr, 0.5, 1000, nullptr,
            "Expected part size across the belt.", NUM(size_y_mm)},
    KeySpec{"size.tolerance_mm", KeyType::number, "mm", "1", 0, 100, nullptr,
            "Allowed deviation of each measured size.", NUM(size_tolerance_mm)},
    KeySpec{"defect.threshold", KeyType::number, "gray levels", "40", 1, 255, nullptr,
            "Deviation from the golden template (after gain fit) that marks a defect pixel.",
            NUM(defect_threshold)},
    KeySpec{"defect.min_area_mm2", KeyType::number, "mm^2", "2", 0, 10000, nullptr,
            "Smallest connected defect area that rejects a part.", NUM(min_defect_area_mm2)},
    KeySpec{"reasons.no_match", KeyType::boolean, "", "true", 0, 0, nullptr,
            "Reject a part the template does not match at all.", BOOL(reasons.no_match)},
    KeySpec{"reasons.low_score", KeyType::boolean, "", "true", 0, 0, nullptr,
            "Reject a part whose best score is below min_score.", BOOL(reasons.low_score)},
    KeySpec{"reasons.defect", KeyType::boolean, "", "true", 0, 0, nullptr,
            "Reject a part with a defect of at least min_area_mm2.", BOOL(reasons.defect)},
    KeySpec{"reasons.size", KeyType::boolean, "", "true", 0, 0, nullptr,
            "Reject a part whose size is out of tolerance.", BOOL(reasons.size)},
    KeySpec{"reasons.missing_hole", KeyType::boolean, "", "true", 0, 0, nullptr,
            "Reject a part that covers a through-hole of template.belt (the hole not drilled, or "
            "half covered).", BOOL(reasons.missing_hole)},
    KeySpec{"light.gain_min", KeyType::number, "ratio", "0.85", 0.1, 1, nullptr,
            "Lowest lighting gain (against the teach samples) every good part must still pass at; "
            "teach checks the recipe against it.", NUM(light.gain_min)},
    KeySpec{"light.gain_max", KeyType::number, "ratio", "1.15", 1, 10, nullptr,
            "Highest lighting gain teach checks the recipe against.", NUM(light.gain_max)},
    KeySpec{"light.offset_gray", KeyType::number, "gray levels", "8", 0, 100, nullptr,
            "Grey-level offset (+ and -) teach checks the recipe against.", NUM(light.offset_gray)},
    KeySpec{"light.vignetting", KeyType::number, "ratio", "0.1", 0, 0.5, nullptr,
            "Light falloff towards the frame's corners (1 - v r^2 / r_corner^2) teach checks the "
            "recipe against.", NUM(light.vignetting)},
    KeySpec{"max_parts_in_view", KeyType::integer, "parts", "4", 1, 64, nullptr,
            "Most parts searched for in one frame.", INT(max_parts_in_view)},
    KeySpec{"template.image", KeyType::file, "", nullptr, 0, 0, nullptr,
            "Golden template: 8-bit gray PNG or PGM inside the recipe folder.",
            FILE_(template_image_file)},
    KeySpec{"template.mask", KeyType::file, "", "", 0, 0, nullptr,
            "Optional mask, same size as the image: >= 128 = part, else don't care.",
            FILE_(template_mask_file)},
    KeySpec{"template.belt", KeyType::file, "", "", 0, 0, nullptr,
            "Optional belt mask, same size as the image, where every taught good showed the belt: "
            ">= 192 = a hole through the part (its pixels must look like the belt, not the part), "
            "64..191 = belt around the part (the belt level they are compared with), else neither.",
            FILE_(template_belt_file)},
    KeySpec{"template.px_per_mm", KeyType::number, "px/mm", "3", 0.1, 100, nullptr,
            "Image scale at which the template was taught.", NUM(template_px_per_mm)},
    KeySpec{"template.origin_x_px", KeyType::number, "px", "0", -2000, 2000, nullptr,
            "The part's point (a model origin, a fixture point), template px right of the template's "
            "centre; turned with the part. Reported as the part's x/y; within the template.",
            NUM(origin_x_px)},
    KeySpec{"template.origin_y_px", KeyType::number, "px", "0", -2000, 2000, nullptr,
            "The part's point, template px below the template's centre (see origin_x_px).",
            NUM(origin_y_px)},
};

#undef NUM
#undef INT
#undef BOOL
#undef TEXT
#undef FILE_

const char* type_name(KeyType t) {
  switch (t) {
    case KeyType::integer: return "integer";
    case KeyType::number: return "number";
    case KeyType::boolean: return "true/false";
    case KeyType::text: return "string";
    case KeyType::choice: return "choice";
    case KeyType::file: return "file";
  }
  return "?";
}

std::string range_text(const KeySpec& k) {
  switch (k.type) {
    case KeyType::integer:
    case KeyType::number: return num(k.min) + " .. " + num(k.max);
    case KeyType::text:
      return std::string(k.choices) + ", " + num(k.min) + ".." + num(k.max) + " chars";
    case KeyType::choice: {
      std::string c = k.choices;
      for (auto& ch : c)
        if (ch == '|') ch = ',';
      return c;
    }
    case KeyType::boolean: return "true, false";
    case KeyType::file: return "relative path inside the folder";
  }
  return "";
}

}  // namespace

std::span<const KeySpec> recipe_keys() { return kKeys; }

const KeySpec* find_key(std::string_view key) {
  for (const KeySpec& k : kKeys)
    if (key == k.key) return &k;
  return nullptr;
}

std::string expectation(const KeySpec& k) {
  switch (k.type) {
    case KeyType::integer: return "an integer in [" + num(k.min) + ", " + num(k.max) + "]";
    case KeyType::number: return "a number in [" + num(k.min) + ", " + num(k.max) + "]";
    case KeyType::boolean: return "true or false";
    case KeyType::text:
      return "a string of " + num(k.min) + " to " + num(k.max) + " characters (" + k.choices + ")";
    case KeyType::choice: return "one of " + range_text(k);
    case KeyType::file: return "a relative path to a file inside the recipe folder";
  }
  return "";
}

std::string schema_markdown() {
  std::ostringstream o;
  o << "| key | type | unit | default | range | description |\n";
  o << "|---|---|---|---|---|---|\n";
  for (const KeySpec& k : kKeys) {
    std::string def = k.default_text == nullptr ? "required"
                      : std::string(k.default_text).empty() ? "(none)"
                                                            : k.default_text;
    o << "| `" << k.key << "` | " << type_name(k.type) << " | " << (*k.unit ? k.unit : "-")
      << " | " << def << " | " << range_text(k) << " | " << k.description << " |\n";
  }
  return o.str();
}

std::string to_yaml(const Recipe& r) {
  std::ostringstream o;
  std::string group;
  for (const KeySpec& k : kKeys) {
    const std::string key = k.key;
    const auto dot = key.find('.');
    const std::string g = dot == std::string::npos ? "" : key.substr(0, dot);
    const std::string leaf = dot == std::string::npos ? key : key.substr(dot + 1);
    std::string value = k.show(r);
    if (k.type == KeyType::text || k.type == KeyType::file) {
      if (value.empty() && k.default_text != nullptr) continue;  // optional and unset
      std::string q = "\"";
      for (char c : value) {
        if (c == '"' || c == '\\') q += '\\';
        q += c;
      }
      value = q + "\"";
    }
    if (g != group && !g.empty()) o << g << ":\n";
    group = g;
    o << (g.empty() ? "" : "  ") << leaf << ": " << value << "\n";
  }
  return o.str();
}

}  // namespace recipes
