#pragma once
// What the cell decides about one part.
#include <array>
#include <cstddef>

namespace cell::line {

// Every part that enters the inspection zone gets exactly one verdict: accept, or reject with one
// of these reasons. A part that leaves the view without one is rejected as not_inspected.
// missing_hole: a through-hole of the part (where every taught good showed the belt) is covered.
// Appended, so the codes the PLC and the records already hold keep their meaning.
enum class Reason : int { none = 0, no_match, low_score, defect, size, not_inspected, missing_hole };
constexpr std::size_t kReasonCount = 7;

const char* to_string(Reason r);

struct Verdict {
  bool accept = false;
  Reason reason = Reason::not_inspected;
};

}  // namespace cell::line
