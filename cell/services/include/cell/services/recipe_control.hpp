#pragma once
// The one path by which a running cell changes recipe, whoever asks: the PLC (by product number,
// over Modbus) or the operator (by name or number, over the control channel). The recipe is
// loaded from the library and its matching model built first; only a recipe that loads whole is
// handed to the loop, between frames, so a failed switch leaves the old recipe running. Parts
// already judged keep their verdicts; every part not yet judged, in view or still coming, is
// judged by the new recipe alone.
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "calibration/belt_frame.hpp"
#include "cell/services/control_channel.hpp"
#include "cell/line/inspector.hpp"
#include "plc_io/clock.hpp"
#include "recipes/library.hpp"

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
  // only the library: safe on any thread, leaves the running cell alone. A number is found through
  // an index of the library made once (and made again when the text of any recipe file changed, a
  // folder no longer holds the number it was indexed under, or a number is not in it), so one change
  // decodes one recipe, not all of them.
  PreparedRecipe prepare(const std::string& which) const;
  // On the processing thread, between frames: hands a prepared recipe to the loop (or refuses),
  // logs the outcome on stderr naming `who` asked, and counts it (Counters::recipe_switches).
  SwitchOutcome apply(CellLoop& loop, PreparedRecipe prepared, const std::string& who);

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
  recipes::RecipeResult load_number(const recipes::RecipeLibrary& library, int number) const;
  void index(const recipes::RecipeLibrary& library) const;  // caller holds index_mutex_
  std::size_t library_text_hash() const;

  // Product number -> its folder's name, or why that number cannot be loaded (two recipes share it).
  struct Indexed {
    std::string name;
    std::optional<recipes::RecipeError> error;
  };
  mutable std::mutex index_mutex_;
  mutable std::optional<std::map<int, Indexed>> index_;
  mutable std::size_t index_text_hash_ = 0;
  std::filesystem::path library_;
  calibration::BeltFrame frame_;
  std::string active_name_;
  int active_number_ = 0;
  std::uint64_t last_sequence_ = 0;
  std::string switched_by_;
};

// The PLC's recipe changes, prepared on a thread of their own so the frame thread only swaps a
// prepared recipe in (RecipeSwitcher::apply). The newest request wins: one asked for while another
// is being prepared replaces it, and the older one is dropped unapplied. At most one preparation
// starts per `min_interval_ns`, so a PLC toggling the change bit cannot keep a core busy building
// recipes beside the loop.
class RecipeChangeWorker {
 public:
  RecipeChangeWorker(const RecipeSwitcher& switcher, plc_io::TimeNs min_interval_ns);
  ~RecipeChangeWorker();
  RecipeChangeWorker(const RecipeChangeWorker&) = delete;
  RecipeChangeWorker& operator=(const RecipeChangeWorker&) = delete;

  void request(int number);                       // any thread; never blocks on a preparation
  std::optional<PreparedRecipe> take_prepared();  // the newest request's recipe, once it is ready
  std::uint64_t requests() const;                 // asked for since the start
  std::uint64_t prepared() const;                 // preparations run (a storm: far fewer than asked)
  std::uint64_t superseded() const;               // dropped for a newer request

 private:
  void run();

  const RecipeSwitcher& switcher_;
  const plc_io::TimeNs min_interval_ns_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::optional<int> asked_;               // the newest request not yet taken up
  std::optional<PreparedRecipe> ready_;    // prepared, not yet applied
  std::uint64_t requests_ = 0, prepared_ = 0, superseded_ = 0;
  bool running_ = true;
  std::thread thread_;
};

// The control channel's requests: `switch NAME|NUMBER` and `status`. The recipe is prepared on
// the channel's thread and applied by the processing thread.
ControlDecision decide_control_request(RecipeSwitcher& switcher, const std::string& request);

}  // namespace cell::services
