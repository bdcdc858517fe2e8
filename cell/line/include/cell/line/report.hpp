#pragma once
// The table a run ends with: what the cell decided and how it kept time, then, when the run was
// scored against a truth (challenge parts, the simulator's), the verdicts against it, and, when a
// reject arm recorded where it struck (the simulator's), the strikes. One table for the simulated
// line, footage and a live line; the JSON keys are in the README.
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cell/line/cell_loop.hpp"
#include "cell/line/head_follow.hpp"
#include "cell/line/truth.hpp"

namespace cell::line {

// Where the arm struck against where each rejected part's leading edge was (the simulator knows).
struct ArmScore {
  std::uint64_t strikes = 0;
  std::uint64_t strikes_on_rejected_part = 0;  // struck the part the cell had rejected
  std::uint64_t strikes_on_wrong_part = 0;     // struck a part that was not rejected, or nothing
  std::uint64_t rejected_not_struck = 0;       // rejected parts the arm never hit
  std::uint64_t strikes_outside_tolerance = 0; // on the rejected part, but further than the tolerance
  double error_mean_mm = 0;                    // |leading edge - arm| at the strike, mean
  double error_bias_mm = 0;                    // (leading edge - arm) at the strike, mean: + = late
  double error_max_mm = 0;
  bool all_right() const {
    return rejected_not_struck == 0 && strikes_on_wrong_part == 0 && strikes_outside_tolerance == 0;
  }
  ArmScore& operator+=(const ArmScore& o);
};

struct RunTable {
  std::string label;  // the product or the recipe
  double belt_speed_mm_s = 0;
  double frame_rate_hz = 0;
  double strike_tolerance_mm = 1.0;
  Counters counters;
  LoopTiming timing;
  std::optional<TruthScore> truth;  // scored against a truth
  std::optional<ArmScore> arm;      // an arm that recorded its strikes
  std::optional<HeadReport> head;   // a pan/tilt head followed accepted parts
  // Every verdict right against the truth and every strike right, as far as they were scored.
  bool all_right() const { return (!truth || truth->all_right()) && (!arm || arm->all_right()); }
};

// Several runs of one cell (products in turn) as one: counts add, distributions merge.
RunTable sum_tables(const std::vector<RunTable>& tables);

nlohmann::json to_json(const RunTable& t);
// One verdict as an --events line, with the known part it is about when the run had a truth.
nlohmann::json event_json(const PartEvent& e, const std::optional<KnownPart>& part, bool scored);
// Per run, and their total when there are several.
std::string format_tables(const std::vector<RunTable>& tables);

}  // namespace cell::line
