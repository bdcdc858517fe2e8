#pragma once
// A guarded YAML reader for configuration files (recipes, calibration, cell config), on
// yaml-cpp's event API (YAML::Parser + EventHandler): the one YAML library of the product.
// The text is checked as a stream of parser events BEFORE anything is built, so the traps of a
// plain tree loader cannot bite: anchors and aliases ("billion laughs"), tags, duplicate keys,
// several documents, deep nesting, huge files and huge scalars are refused with the line.
// What comes out is flat: every leaf is named by its dotted key ("match.min_score").
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace safe_input {

// Limits applied before and while parsing. The defaults suit hand-written configuration files.
struct Limits {
  std::uintmax_t max_file_bytes = 64 * 1024;  // a recipe is about 1 KiB
  int max_depth = 6;                          // mappings/sequences nested inside each other
  std::size_t max_events = 4000;              // parser events (roughly nodes) in the whole file
  std::size_t max_scalar_bytes = 1024;        // one value or key
  std::size_t max_sequence_items = 1000;
};

enum class Kind { scalar, sequence, mapping };

// One node of the document, named by its dotted key. Mappings appear too (so a caller can say
// "expected a number, got a mapping"); a sequence holds its scalar items in `items`.
struct Entry {
  std::string key;
  Kind kind = Kind::scalar;
  std::string text;                // scalar value ("" for null / empty)
  bool plain = true;               // unquoted scalar (numbers and booleans must be plain)
  int line = 0;                    // 1-based line of the value
  std::vector<std::string> items;  // sequence of scalars
};

struct Document {
  std::vector<Entry> entries;  // in file order
  const Entry* find(std::string_view key) const;
};

// Why a file or value was refused. `line` is 0 when the problem is not at one line.
struct Error {
  std::string key;       // dotted key, "" when the whole file is at fault
  int line = 0;
  std::string expected;  // what would have been accepted
  std::string got;       // what was found (may be empty)
};

// The result of parsing: a document or an error.
using ParseResult = std::variant<Document, Error>;

ParseResult parse_text(std::string_view text, const Limits& limits = {});
// Refuses non-regular files and files over limits.max_file_bytes before reading them.
ParseResult parse_file(const std::filesystem::path& file, const Limits& limits = {});

// Strict scalar conversions (YAML 1.1 ambiguities refused): numbers must be plain decimal
// literals, finite; booleans are exactly true/false. nullopt when the text does not qualify.
std::optional<std::int64_t> to_int(const Entry& e);
std::optional<double> to_double(const Entry& e);
std::optional<bool> to_bool(const Entry& e);

// "a string", "a mapping", "nothing", or the quoted scalar: for the `got` part of a message.
std::string describe(const Entry& e);

}  // namespace safe_input
