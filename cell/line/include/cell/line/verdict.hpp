#pragma once
// What the cell decides about one part.
#include <array>
#include <cstddef>

namespace cell::line {

// Every part that enters the inspection zone gets exactly one verdict: accept, or reject with one
// of these reasons. A part that leaves the view without one is rejected as not_inspected.
enum class Reason : int { none = 0, no_match, low_score, defect, size, not_inspected };
constexpr std::size_t kReasonCount = 6;

const char* to_string(Reason r);

struct Verdict {
  bool accept = false;
  Reason reason = Reason::not_inspected;
};

}  // namespace cell::line
