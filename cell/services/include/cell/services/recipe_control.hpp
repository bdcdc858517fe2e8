#pragma once
// The one path by which a running cell changes recipe, whoever asks: the PLC (by product number,
// over Modbus) or the operator (by name or number, over the control channel). The recipe is
// loaded from the library and its matching model built first; only a recipe that loads whole is
// handed to the loop, between frames, so a failed switch leaves the old recipe running. Parts
// already judged keep their verdicts; every part not yet judged, in view or still coming, is
// judged by the new recipe alone.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

#include "calibration/belt_frame.hpp"
#include "cell/services/control_channel.hpp"
#include "cell/line/inspector.hpp"

namespace cell::services {

// The line's own types, as the services speak of them.
using line::CellLoop;
using line::Inspector;

class CellLoop;

// A recipe ready to run, or why there is none.
struct PreparedRecipe {
  std::string asked;                  // what was asked for, as given
  std::optional<Inspector> inspector;
  std::string why;                    // when there is no inspector
};

struct SwitchOutcome {
  bool switched = false;
  std::string reply;  // one line: "switched: ..." or "refused: ..."
  std::string why;    // when refused
};

class RecipeSwitcher {
 public:
  RecipeSwitcher(std::filesystem::path library, calibration::BeltFrame frame);

  // Loads `which` (a recipe name, or a product number in decimal) and builds its inspector. Reads
  // only the library: safe on any thread, leaves the running cell alone.
  PreparedRecipe prepare(const std::string& which) const;
  // On the processing thread, between frames: hands a prepared recipe to the loop (or refuses),
  // logs the outcome on stderr naming `who` asked, and counts it (Counters::recipe_switches).
  SwitchOutcome apply(CellLoop& loop, PreparedRecipe prepared, const std::string& who);
  // prepare() then apply(), both on the processing thread (the PLC's recipe change).
  SwitchOutcome switch_to(CellLoop& loop, const std::string& which, const std::string& who);

  // A new loop started with `recipe` (each product batch of the simulated line).
  void started(const recipes::Recipe& recipe);
  // The loop gave verdict `sequence` (the event sink); a switch says after which part it applies.
  void note_verdict(std::uint64_t sequence) { last_sequence_ = sequence; }
  const std::string& active_name() const { return active_name_; }
  // Who asked for the last switch that took (for the records' recipe_change event).
  const std::string& switched_by() const { return switched_by_; }
  // "active: NAME (NUMBER); switches N; last part sequence S" for the operator.
  std::string status(const CellLoop& loop) const;

 private:
  std::string active_label() const;

  std::filesystem::path library_;
  calibration::BeltFrame frame_;
  std::string active_name_;
  int active_number_ = 0;
  std::uint64_t last_sequence_ = 0;
  std::string switched_by_;
};

// The control channel's requests: `switch NAME|NUMBER` and `status`. The recipe is prepared on
// the channel's thread and applied by the processing thread.
ControlDecision decide_control_request(RecipeSwitcher& switcher, const std::string& request);

}  // namespace cell::services
