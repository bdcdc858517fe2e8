#pragma once
// The simulated line's truth, for scoring a run: the parts it drew in the challenge-part format
// (docs/truth.md), where the cell's verdicts place them, and where its arm struck.
#include <vector>

#include "cell/line/report.hpp"
#include "cell/line/truth.hpp"
#include "cell/sim/line.hpp"

namespace cell::sim {

// Every part the line carries, in its belt frame (the cell's, when the cell knows the line exactly).
line::Truth truth_of(const Line& line);

// A verdict's part in the line's own travel: the cell's travel may differ from it (a configured belt
// speed that is not the belt's), so it is placed from where it was seen, when.
line::PlaceOf place_on(const Line& line);

// The arm's strikes against the verdicts: which rejected part each struck, and how far from its
// leading edge.
line::ArmScore arm_score(const Line& line, const std::vector<line::JoinedVerdict>& verdicts, double tolerance_mm);

}  // namespace cell::sim
