#include "plc_io/io_status.hpp"

namespace plc_io {

const char* to_string(IoCode code) {
  switch (code) {
    case IoCode::ok: return "ok";
    case IoCode::not_open: return "not_open";
    case IoCode::unavailable: return "unavailable";
    case IoCode::timeout: return "timeout";
    case IoCode::protocol: return "protocol";
    case IoCode::config: return "config";
    case IoCode::hardware: return "hardware";
    case IoCode::end_of_stream: return "end_of_stream";
    case IoCode::bad_value: return "bad_value";
  }
  return "unknown";
}

}  // namespace plc_io
