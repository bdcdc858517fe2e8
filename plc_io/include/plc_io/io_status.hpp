#pragma once
// A runtime device result: a code and one sentence. Devices return it instead of throwing, so a
// fault reaches the loop as data and the cell can move to its safe state (STYLE: three kinds of error).
#include <string>
#include <utility>

namespace plc_io {

enum class IoCode { ok, not_open, unavailable, timeout, protocol, config, hardware, end_of_stream, bad_value };

struct IoStatus {
  IoCode code = IoCode::ok;
  std::string message;

  bool ok() const { return code == IoCode::ok; }
  static IoStatus success() { return {}; }
  static IoStatus fail(IoCode c, std::string why) { return {c, std::move(why)}; }
};

const char* to_string(IoCode code);

}  // namespace plc_io
