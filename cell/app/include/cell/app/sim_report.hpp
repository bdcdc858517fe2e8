#pragma once
// Scores a simulated run against the simulator's truth: the confusion table and the reject
// position error. Only the simulated line knows the truth, so only `cell run` on it prints this.
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cell/line/cell_loop.hpp"
#include "cell/sim/line.hpp"

namespace cell::app {

// The line, as the commands and the composition root speak of it.
using namespace cell::line;

struct RunTable {
  std::string product;
  double belt_speed_mm_s = 0;
  double frame_rate_hz = 0;
  // What the cell decided.
  Counters counters;
  // Against the truth.
  std::uint64_t parts_on_belt = 0;
  std::uint64_t defective_on_belt = 0;
  std::uint64_t correct_accepts = 0;
  std::uint64_t correct_rejects = 0;
  std::uint64_t escapes = 0;         // defective parts accepted
  std::uint64_t false_rejects = 0;   // good parts rejected
  std::uint64_t never_judged = 0;    // parts with no verdict at all
  std::uint64_t duplicate_verdicts = 0;  // a second verdict for one part
  // What the arm did.
  std::uint64_t strikes = 0;
  std::uint64_t strikes_on_rejected_part = 0;  // struck the part the cell had rejected
  std::uint64_t strikes_on_wrong_part = 0;     // struck a part that was not rejected, or nothing
  std::uint64_t rejected_not_struck = 0;       // rejected parts the arm never hit
  double reject_error_mean_mm = 0;             // |leading edge - arm| at the strike, mean
  double reject_error_bias_mm = 0;             // (leading edge - arm) at the strike, mean: + = late
  double reject_error_max_mm = 0;
  double strike_tolerance_mm = 1.0;            // a strike further than this from the edge missed its point
  std::uint64_t strikes_outside_tolerance = 0; // strikes on the rejected part, but further than that
  LoopTiming timing;                           // how far behind the belt the loop worked
  // Every verdict right, and the arm struck every rejected part within the tolerance and nothing else.
  bool all_right() const {
    return escapes == 0 && false_rejects == 0 && never_judged == 0 && rejected_not_struck == 0 &&
           strikes_on_wrong_part == 0 && strikes_outside_tolerance == 0;
  }
};

// The truth part a verdict is about: nearest belt-fixed centre within half a part length.
struct JudgedPart {
  PartEvent event;
  std::optional<sim::TruthPart> truth;  // a copy: the line is gone when the report is written
};

RunTable score_run(const sim::Line& line, const std::vector<PartEvent>& events,
                   const Counters& counters, std::vector<JudgedPart>* judged = nullptr,
                   double strike_tolerance_mm = 1.0);

RunTable sum_tables(const std::vector<RunTable>& tables);

nlohmann::json to_json(const RunTable& t);
nlohmann::json event_json(const JudgedPart& p);
std::string format_tables(const std::vector<RunTable>& tables);  // per product + total

}  // namespace cell::app
