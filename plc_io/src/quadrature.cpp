#include "plc_io/quadrature.hpp"

namespace plc_io {
namespace {
// delta[previous][current] for states (a << 1) | b; 2 marks an impossible double change.
constexpr int delta[4][4] = {
    {0, +1, -1, 2},   // from 00: 01 forward, 10 back
    {-1, 0, 2, +1},   // from 01: 11 forward, 00 back
    {+1, 2, 0, -1},   // from 10: 00 forward, 11 back
    {2, -1, +1, 0},   // from 11: 10 forward, 01 back
};
}  // namespace

void QuadratureDecoder::reset(bool a, bool b) { state_ = (a ? 2u : 0u) | (b ? 1u : 0u); }

void QuadratureDecoder::on_levels(bool a, bool b) {
  const unsigned next = (a ? 2u : 0u) | (b ? 1u : 0u);
  const int d = delta[state_][next];
  if (d == 2) ++errors_;
  else count_ += d;
  state_ = next;
}

void QuadratureDecoder::on_line(bool is_a, bool level) {
  const bool a = is_a ? level : (state_ & 2u) != 0;
  const bool b = is_a ? (state_ & 1u) != 0 : level;
  on_levels(a, b);
}

}  // namespace plc_io
