#include "safe_input/yaml.hpp"

#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/exceptions.h>
#include <yaml-cpp/mark.h>
#include <yaml-cpp/parser.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <system_error>

// The one YAML library of the product is yaml-cpp. Its event API (YAML::Parser with an
// EventHandler) reports anchors, aliases, tags and every node as it reads them, before anything
// is built, so the file is checked as a stream and nothing is ever expanded.

namespace safe_input {
namespace {

struct Frame {
  Kind kind = Kind::mapping;
  std::string key;                  // dotted key of this container
  std::size_t entry_index = 0;      // its Entry in the document (sequences collect items there)
  bool want_key = true;             // mapping: next scalar is a key
  std::string pending_key;          // mapping: the key whose value comes next
  int pending_line = 0;             // mapping: that key's line
  std::map<std::string, int> seen;  // mapping: key -> line, for duplicate detection
};

bool valid_key(std::string_view k) {
  if (k.empty()) return false;
  for (char c : k) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_';
    if (!ok) return false;
  }
  return true;
}

std::string join(const std::string& prefix, const std::string& key) {
  return prefix.empty() ? key : prefix + "." + key;
}

int line_of(const YAML::Mark& m) { return m.line + 1; }

// The first byte that is not valid UTF-8 (overlong forms, surrogates and code points past
// U+10FFFF included), or npos. yaml-cpp replaces such bytes silently; we refuse them.
std::size_t invalid_utf8_at(std::string_view t) {
  std::size_t i = 0;
  while (i < t.size()) {
    const auto c = static_cast<unsigned char>(t[i]);
    std::size_t n = 0;
    std::uint32_t cp = 0, min = 0;
    if (c < 0x80) { ++i; continue; }
    if ((c & 0xE0) == 0xC0) { n = 1; cp = c & 0x1Fu; min = 0x80; }
    else if ((c & 0xF0) == 0xE0) { n = 2; cp = c & 0x0Fu; min = 0x800; }
    else if ((c & 0xF8) == 0xF0) { n = 3; cp = c & 0x07u; min = 0x10000; }
    else return i;
    for (std::size_t k = 1; k <= n; ++k) {
      if (i + k >= t.size()) return i;
      const auto d = static_cast<unsigned char>(t[i + k]);
      if ((d & 0xC0) != 0x80) return i;
      cp = (cp << 6) | (d & 0x3Fu);
    }
    if (cp < min || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) return i;
    i += n + 1;
  }
  return std::string_view::npos;
}

// Thrown from the handler to stop the parser at the first refusal.
struct Refused {
  Error error;
};

// Builds the flat document from yaml-cpp's events, refusing what a config file never needs.
// `text` is the source the marks point into: it tells a quoted scalar from a plain one, and an
// explicit tag from the non-specific one yaml-cpp reports for both.
class Builder final : public YAML::EventHandler {
 public:
  Builder(std::string_view text, const Limits& limits) : text_(text), limits_(limits) {}

  ParseResult run() {
    std::istringstream in{std::string(text_)};
    YAML::Parser parser(in);
    try {
      if (!parser.HandleNextDocument(*this)) return Error{"", 0, "a YAML mapping of keys", "an empty file"};
      if (parser.HandleNextDocument(*this))  // OnDocumentStart refuses a second one: not reached
        return Error{"", 0, "a single YAML document", "a second one"};
    } catch (const Refused& r) {
      return r.error;
    } catch (const YAML::Exception& e) {
      return parser_error(e);
    }
    return std::move(doc_);
  }

  void OnDocumentStart(const YAML::Mark& mark) override {
    count();
    if (++documents_ > 1) refuse("", line_of(mark), "a single YAML document", "a second one");
  }
  void OnDocumentEnd() override { count(); }

  void OnAnchor(const YAML::Mark& mark, const std::string& name) override {
    refuse(current_key(), line_of(mark), "no anchors or aliases (&name / *name)", "anchor &" + name);
  }
  void OnAlias(const YAML::Mark& mark, YAML::anchor_t) override {
    refuse(current_key(), line_of(mark), "no anchors or aliases (&name / *name)", "an alias");
  }

  void OnNull(const YAML::Mark& mark, YAML::anchor_t) override {
    count();
    on_value(mark, null_text(mark), true);
  }
  void OnScalar(const YAML::Mark& mark, const std::string& tag, YAML::anchor_t, const std::string& value) override {
    count();
    check_tag(mark, tag, tag == "?" || tag == "!");
    check_closed(mark);
    on_value(mark, value, tag == "?");
  }

  void OnSequenceStart(const YAML::Mark& mark, const std::string& tag, YAML::anchor_t, YAML::EmitterStyle::value) override {
    count();
    check_tag(mark, tag, tag == "?");
    open(mark, Kind::sequence);
  }
  void OnMapStart(const YAML::Mark& mark, const std::string& tag, YAML::anchor_t, YAML::EmitterStyle::value) override {
    count();
    check_tag(mark, tag, tag == "?");
    open(mark, Kind::mapping);
  }
  void OnSequenceEnd() override { close(); }
  void OnMapEnd() override { close(); }

 private:
  void count() {
    if (++events_ > limits_.max_events)
      refuse("", 0, "at most " + std::to_string(limits_.max_events) + " YAML nodes", "more");
  }

  char source_at(const YAML::Mark& m) const {
    return m.pos >= 0 && static_cast<std::size_t>(m.pos) < text_.size() ? text_[static_cast<std::size_t>(m.pos)] : '\0';
  }

  // Tags (!!binary, !!python/..., !local) change what a value means: refused on every node. yaml-cpp
  // reports "?" for a plain node and "!" for a quoted scalar, and "!" too for an explicit "!" tag:
  // the source at the node's mark tells them apart.
  void check_tag(const YAML::Mark& mark, const std::string& tag, bool non_specific) {
    if (non_specific && source_at(mark) != '!') return;
    refuse(current_key(), line_of(mark), "no YAML tags", "tag " + (tag == "!" ? std::string("!") : tag));
  }

  // yaml-cpp 0.7 takes a quoted scalar left open at the end of the file as if it were closed
  // there; libyaml (and the YAML spec) do not, and neither do we.
  void check_closed(const YAML::Mark& mark) const {
    const char q = source_at(mark);
    if (q != '"' && q != '\'') return;
    for (std::size_t i = static_cast<std::size_t>(mark.pos) + 1; i < text_.size(); ++i) {
      if (q == '"' && text_[i] == '\\') {
        ++i;  // an escape: the next character is taken as it is
        continue;
      }
      if (text_[i] != q) continue;
      if (q == '\'' && i + 1 < text_.size() && text_[i + 1] == '\'') {
        ++i;  // '' is a quote inside single quotes
        continue;
      }
      return;
    }
    refuse(current_key(), line_of(mark), "well-formed YAML (UTF-8 text)", "a quoted string that is never closed");
  }

  // A plain null ("~", "null", or nothing): its own text when it is at the mark, else "".
  std::string null_text(const YAML::Mark& mark) const {
    if (mark.pos < 0) return "";
    const std::string_view rest = text_.substr(static_cast<std::size_t>(mark.pos));
    if (!stack_.empty() && stack_.back().kind == Kind::mapping && !stack_.back().want_key &&
        line_of(mark) != stack_.back().pending_line)
      return "";  // an empty value: the mark is the next token's
    for (std::string_view word : {"~", "null", "Null", "NULL"})
      if (rest.substr(0, word.size()) == word &&
          (rest.size() == word.size() || !valid_key(rest.substr(word.size(), 1))))
        return std::string(word);
    return "";
  }

  void on_value(const YAML::Mark& mark, std::string text, bool plain) {
    int line = line_of(mark);
    if (text.size() > limits_.max_scalar_bytes)
      refuse(current_key(), line, "a value of at most " + std::to_string(limits_.max_scalar_bytes) + " bytes",
             std::to_string(text.size()) + " bytes");
    if (stack_.empty()) refuse("", line, "a YAML mapping of keys at the top level", "a single value");
    Frame& top = stack_.back();
    if (top.kind == Kind::sequence) {
      Entry& seq = doc_.entries[top.entry_index];
      if (seq.items.size() >= limits_.max_sequence_items)
        refuse(top.key, line, "at most " + std::to_string(limits_.max_sequence_items) + " items", "more");
      seq.items.push_back(std::move(text));
      return;
    }
    if (top.want_key) return on_key(top, std::move(text), plain && source_at(mark) != '~', line);
    top.want_key = true;
    if (text.empty() && plain) line = top.pending_line;  // nothing given: where its key is
    doc_.entries.push_back(Entry{join(top.key, top.pending_key), Kind::scalar, std::move(text), plain, line, {}});
  }

  void on_key(Frame& top, std::string text, bool plain, int line) {
    if (!plain || !valid_key(text))
      refuse(join(top.key, text), line, "a plain key of letters, digits and _", "'" + text + "'");
    if (auto it = top.seen.find(text); it != top.seen.end())
      refuse(join(top.key, text), line, "each key once (first given at line " + std::to_string(it->second) + ")",
             "a duplicate");
    top.seen.emplace(text, line);
    top.pending_key = std::move(text);
    top.pending_line = line;
    top.want_key = false;
  }

  void open(const YAML::Mark& mark, Kind kind) {
    const int line = line_of(mark);
    if (static_cast<int>(stack_.size()) >= limits_.max_depth)
      refuse(current_key(), line, "at most " + std::to_string(limits_.max_depth) + " levels of nesting", "deeper");
    Frame f;
    f.kind = kind;
    if (stack_.empty()) {
      if (kind == Kind::sequence) refuse("", line, "a YAML mapping of keys at the top level", "a sequence");
    } else {
      Frame& top = stack_.back();
      if (top.kind == Kind::sequence) refuse(top.key, line, "a sequence of plain values", "a nested sequence or mapping");
      if (top.want_key) refuse(top.key, line, "a plain key", "a mapping or sequence as a key");
      top.want_key = true;
      f.key = join(top.key, top.pending_key);
      f.entry_index = doc_.entries.size();
      doc_.entries.push_back(Entry{f.key, kind, "", true, line, {}});
    }
    stack_.push_back(std::move(f));
  }

  void close() {
    count();
    if (!stack_.empty()) stack_.pop_back();
  }

  std::string current_key() const {
    if (stack_.empty()) return "";
    const Frame& top = stack_.back();
    if (top.kind == Kind::mapping && !top.want_key) return join(top.key, top.pending_key);
    return top.key;
  }

  ParseResult parser_error(const YAML::Exception& e) {
    const int line = e.mark.is_null() ? 0 : line_of(e.mark);
    // An alias to an anchor never defined: yaml-cpp stops before it reports the alias.
    if (source_at(e.mark) == '*') return Error{current_key(), line, "no anchors or aliases (&name / *name)", "an alias"};
    return Error{current_key(), line, "well-formed YAML (UTF-8 text)", e.msg.empty() ? "unreadable text" : e.msg};
  }

  [[noreturn]] static void refuse(std::string key, int line, std::string expected, std::string got) {
    throw Refused{Error{std::move(key), line, std::move(expected), std::move(got)}};
  }

  std::string_view text_;
  const Limits& limits_;
  Document doc_;
  std::vector<Frame> stack_;
  int documents_ = 0;
  std::size_t events_ = 0;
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
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);  // a UTF-8 byte order mark
  if (const auto bad = invalid_utf8_at(text); bad != std::string_view::npos) {
    const int line = 1 + static_cast<int>(std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(bad), '\n'));
    return Error{"", line, "well-formed YAML (UTF-8 text)", "a byte that is not UTF-8 at offset " + std::to_string(bad)};
  }
  return Builder(text, limits).run();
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
