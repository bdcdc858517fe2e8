#include "safe_input/yaml.hpp"

#include <yaml.h>

#include <charconv>
#include <cmath>
#include <fstream>
#include <map>
#include <system_error>

namespace safe_input {
namespace {

// Owns a libyaml parser and the current event; libyaml is a C API with explicit cleanup.
class EventStream {
 public:
  explicit EventStream(std::string_view text) {
    yaml_parser_initialize(&parser_);
    yaml_parser_set_input_string(&parser_, reinterpret_cast<const unsigned char*>(text.data()),
                                 text.size());
  }
  ~EventStream() {
    if (has_event_) yaml_event_delete(&event_);
    yaml_parser_delete(&parser_);
  }
  EventStream(const EventStream&) = delete;
  EventStream& operator=(const EventStream&) = delete;

  bool next() {
    if (has_event_) yaml_event_delete(&event_);
    has_event_ = yaml_parser_parse(&parser_, &event_) != 0;
    return has_event_;
  }
  const yaml_event_t& event() const { return event_; }
  const yaml_parser_t& parser() const { return parser_; }

 private:
  yaml_parser_t parser_{};
  yaml_event_t event_{};
  bool has_event_ = false;
};

int line_of(const yaml_event_t& ev) { return static_cast<int>(ev.start_mark.line) + 1; }

struct Frame {
  Kind kind = Kind::mapping;
  std::string key;                  // dotted key of this container
  std::size_t entry_index = 0;      // its Entry in the document (sequences collect items there)
  bool want_key = true;             // mapping: next scalar is a key
  std::string pending_key;          // mapping: the key whose value comes next
  std::map<std::string, int> seen;  // mapping: key -> line, for duplicate detection
};

bool valid_key(std::string_view k) {
  if (k.empty()) return false;
  for (char c : k) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_';
    if (!ok) return false;
  }
  return true;
}

std::string join(const std::string& prefix, const std::string& key) {
  return prefix.empty() ? key : prefix + "." + key;
}

// Walks the event stream once, building the flat document and refusing what a config file
// never needs. Nothing is expanded: an alias is refused where it appears.
class Builder {
 public:
  explicit Builder(const Limits& limits) : limits_(limits) {}

  ParseResult run(std::string_view text) {
    EventStream events(text);
    std::size_t count = 0;
    while (true) {
      if (!events.next()) return parser_error(events.parser());
      const yaml_event_t& ev = events.event();
      if (++count > limits_.max_events)
        return fail("", line_of(ev), "at most " + std::to_string(limits_.max_events) + " YAML nodes",
                    "more");
      if (auto err = handle(ev)) return *err;
      if (ev.type == YAML_STREAM_END_EVENT) break;
    }
    if (documents_ == 0) return fail("", 0, "a YAML mapping of keys", "an empty file");
    return std::move(doc_);
  }

 private:
  std::optional<Error> handle(const yaml_event_t& ev) {
    switch (ev.type) {
      case YAML_DOCUMENT_START_EVENT:
        if (++documents_ > 1) return err("", line_of(ev), "a single YAML document", "a second one");
        return std::nullopt;
      case YAML_ALIAS_EVENT:
        return err(current_key(), line_of(ev), "no anchors or aliases (&name / *name)",
                   "an alias");
      case YAML_SCALAR_EVENT: return on_scalar(ev);
      case YAML_SEQUENCE_START_EVENT:
      case YAML_MAPPING_START_EVENT: return on_open(ev);
      case YAML_SEQUENCE_END_EVENT:
      case YAML_MAPPING_END_EVENT: stack_.pop_back(); return std::nullopt;
      default: return std::nullopt;
    }
  }

  // Anchors and non-default tags are refused on every node: aliases need anchors, and tags
  // (!!binary, !!python/...) change what a value means.
  std::optional<Error> check_node_props(const yaml_char_t* anchor, const yaml_char_t* tag,
                                        bool implicit_tag, int line) {
    if (anchor != nullptr)
      return err(current_key(), line, "no anchors or aliases (&name / *name)",
                 "anchor &" + std::string(reinterpret_cast<const char*>(anchor)));
    if (tag != nullptr && !implicit_tag)
      return err(current_key(), line, "no YAML tags",
                 "tag " + std::string(reinterpret_cast<const char*>(tag)));
    return std::nullopt;
  }

  std::optional<Error> on_scalar(const yaml_event_t& ev) {
    const auto& s = ev.data.scalar;
    const int line = line_of(ev);
    if (auto e = check_node_props(s.anchor, s.tag, s.plain_implicit || s.quoted_implicit, line))
      return e;
    if (s.length > limits_.max_scalar_bytes)
      return err(current_key(), line,
                 "a value of at most " + std::to_string(limits_.max_scalar_bytes) + " bytes",
                 std::to_string(s.length) + " bytes");
    std::string text(reinterpret_cast<const char*>(s.value), s.length);
    const bool plain = s.style == YAML_PLAIN_SCALAR_STYLE;
    if (stack_.empty())
      return err("", line, "a YAML mapping of keys at the top level", "a single value");
    Frame& top = stack_.back();
    if (top.kind == Kind::sequence) {
      Entry& seq = doc_.entries[top.entry_index];
      if (seq.items.size() >= limits_.max_sequence_items)
        return err(top.key, line,
                   "at most " + std::to_string(limits_.max_sequence_items) + " items", "more");
      seq.items.push_back(std::move(text));
      return std::nullopt;
    }
    if (top.want_key) return on_key(top, std::move(text), plain, line);
    top.want_key = true;
    doc_.entries.push_back(Entry{join(top.key, top.pending_key), Kind::scalar, std::move(text),
                                 plain, line, {}});
    return std::nullopt;
  }

  std::optional<Error> on_key(Frame& top, std::string text, bool plain, int line) {
    if (!plain || !valid_key(text))
      return err(join(top.key, text), line, "a plain key of letters, digits and _",
                 "'" + text + "'");
    if (auto it = top.seen.find(text); it != top.seen.end())
      return err(join(top.key, text), line,
                 "each key once (first given at line " + std::to_string(it->second) + ")",
                 "a duplicate");
    top.seen.emplace(text, line);
    top.pending_key = std::move(text);
    top.want_key = false;
    return std::nullopt;
  }

  std::optional<Error> on_open(const yaml_event_t& ev) {
    const int line = line_of(ev);
    const bool is_seq = ev.type == YAML_SEQUENCE_START_EVENT;
    const auto* anchor = is_seq ? ev.data.sequence_start.anchor : ev.data.mapping_start.anchor;
    const auto* tag = is_seq ? ev.data.sequence_start.tag : ev.data.mapping_start.tag;
    const bool implicit = is_seq ? ev.data.sequence_start.implicit : ev.data.mapping_start.implicit;
    if (auto e = check_node_props(anchor, tag, implicit, line)) return e;
    if (static_cast<int>(stack_.size()) >= limits_.max_depth)
      return err(current_key(), line,
                 "at most " + std::to_string(limits_.max_depth) + " levels of nesting", "deeper");
    Frame f;
    f.kind = is_seq ? Kind::sequence : Kind::mapping;
    if (stack_.empty()) {
      if (is_seq) return err("", line, "a YAML mapping of keys at the top level", "a sequence");
    } else {
      Frame& top = stack_.back();
      if (top.kind == Kind::sequence)
        return err(top.key, line, "a sequence of plain values", "a nested sequence or mapping");
      if (top.want_key) return err(top.key, line, "a plain key", "a mapping or sequence as a key");
      top.want_key = true;
      f.key = join(top.key, top.pending_key);
      f.entry_index = doc_.entries.size();
      doc_.entries.push_back(Entry{f.key, f.kind, "", true, line, {}});
    }
    stack_.push_back(std::move(f));
    return std::nullopt;
  }

  std::string current_key() const {
    if (stack_.empty()) return "";
    const Frame& top = stack_.back();
    if (top.kind == Kind::mapping && !top.want_key) return join(top.key, top.pending_key);
    return top.key;
  }

  ParseResult parser_error(const yaml_parser_t& p) {
    const int line = static_cast<int>(p.problem_mark.line) + 1;
    std::string problem = p.problem != nullptr ? p.problem : "unreadable text";
    if (p.context != nullptr) problem = std::string(p.context) + ": " + problem;
    return fail(current_key(), line, "well-formed YAML (UTF-8 text)", problem);
  }

  static std::optional<Error> err(std::string key, int line, std::string expected, std::string got) {
    return Error{std::move(key), line, std::move(expected), std::move(got)};
  }
  static ParseResult fail(std::string key, int line, std::string expected, std::string got) {
    return Error{std::move(key), line, std::move(expected), std::move(got)};
  }

  const Limits& limits_;
  Document doc_;
  std::vector<Frame> stack_;
  int documents_ = 0;
};

}  // namespace

const Entry* Document::find(std::string_view key) const {
  for (const Entry& e : entries)
    if (e.key == key) return &e;
  return nullptr;
}

ParseResult parse_text(std::string_view text, const Limits& limits) {
  if (text.size() > limits.max_file_bytes)
    return Error{"", 0, "a file of at most " + std::to_string(limits.max_file_bytes) + " bytes",
                 std::to_string(text.size()) + " bytes"};
  if (text.find('\0') != std::string_view::npos)
    return Error{"", 0, "text (UTF-8)", "binary data (a NUL byte)"};
  return Builder(limits).run(text);
}

ParseResult parse_file(const std::filesystem::path& file, const Limits& limits) {
  std::error_code ec;
  const auto status = std::filesystem::status(file, ec);
  if (ec || !std::filesystem::exists(status))
    return Error{"", 0, "an existing file", "no such file"};
  if (!std::filesystem::is_regular_file(status))
    return Error{"", 0, "a regular file", "a directory or special file"};
  const auto size = std::filesystem::file_size(file, ec);
  if (ec) return Error{"", 0, "a readable file", ec.message()};
  if (size > limits.max_file_bytes)
    return Error{"", 0, "a file of at most " + std::to_string(limits.max_file_bytes) + " bytes",
                 std::to_string(size) + " bytes"};
  std::ifstream in(file, std::ios::binary);
  if (!in) return Error{"", 0, "a readable file", "permission denied or I/O error"};
  // Read at most the cap + 1, in case the file grew since it was measured.
  std::string text(static_cast<std::size_t>(size) + 1, '\0');
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  text.resize(static_cast<std::size_t>(in.gcount()));
  return parse_text(text, limits);
}

std::optional<std::int64_t> to_int(const Entry& e) {
  if (e.kind != Kind::scalar || !e.plain || e.text.empty()) return std::nullopt;
  std::int64_t v = 0;
  const char* first = e.text.data();
  const char* last = first + e.text.size();
  const auto r = std::from_chars(first, last, v);
  if (r.ec != std::errc{} || r.ptr != last) return std::nullopt;
  return v;
}

std::optional<double> to_double(const Entry& e) {
  if (e.kind != Kind::scalar || !e.plain || e.text.empty()) return std::nullopt;
  // from_chars would accept "nan", "inf" and hex floats: refuse anything but digits . e E + -.
  for (char c : e.text) {
    const bool ok = (c >= '0' && c <= '9') || c == '.' || c == 'e' || c == 'E' || c == '-' ||
                    c == '+';
    if (!ok) return std::nullopt;
  }
  double v = 0.0;
  const char* first = e.text.data();
  const char* last = first + e.text.size();
  const auto r = std::from_chars(first, last, v);
  if (r.ec != std::errc{} || r.ptr != last || !std::isfinite(v)) return std::nullopt;
  return v;
}

std::optional<bool> to_bool(const Entry& e) {
  if (e.kind != Kind::scalar || !e.plain) return std::nullopt;
  if (e.text == "true") return true;
  if (e.text == "false") return false;
  return std::nullopt;
}

std::string describe(const Entry& e) {
  switch (e.kind) {
    case Kind::mapping: return "a mapping";
    case Kind::sequence: return "a sequence";
    case Kind::scalar: break;
  }
  if (e.text.empty() && e.plain) return "nothing";
  std::string shown = e.text.size() > 40 ? e.text.substr(0, 40) + "..." : e.text;
  return e.plain ? "'" + shown + "'" : "the quoted string \"" + shown + "\"";
}

}  // namespace safe_input
