#pragma once
// Pure quadrature (x4) decoding: every edge of A or B is one count, its sign from the Gray-code
// order (00 -> 01 -> 11 -> 10 -> 00 is forward). A jump of both lines at once is not decodable
// and counted as an error (missed edges: the encoder is too fast for the input).
#include <cstdint>

namespace plc_io {

class QuadratureDecoder {
 public:
  void reset(bool a, bool b);
  void on_line(bool is_a, bool level);  // one line's new level (from an edge event)
  void on_levels(bool a, bool b);       // both lines sampled
  std::int64_t count() const { return count_; }
  std::uint64_t errors() const { return errors_; }

 private:
  unsigned state_ = 0;  // (a << 1) | b
  std::int64_t count_ = 0;
  std::uint64_t errors_ = 0;
};

}  // namespace plc_io
