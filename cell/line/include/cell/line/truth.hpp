#pragma once
// Challenge parts: a list of known parts a run is scored against (docs/truth.md). A plant checks a
// cell at shift start by running a set of known good and bad parts through it; footage recorded on
// a line becomes a regression test with its truth file; the simulator writes the truth of what it
// drew in the same format. Each part is placed by its belt coordinate at zero travel in the cell's
// belt frame, so a verdict is joined to the part it is about by where the cell saw it.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "cell/line/cell_loop.hpp"
#include "safe_input/expected.hpp"
#include "safe_input/input_error.hpp"

namespace cell::line {

struct KnownPart {
  std::uint64_t index = 0;   // its place in the file, 0-based
  double u_mm = 0.0;         // centre's belt coordinate at zero travel (x from the optical axis)
  double y_mm = 0.0;         // across the belt, from the optical axis
  double length_mm = 0.0;    // extent along the belt (0: unknown; a verdict then joins within 10 mm)
  bool good = true;
  std::string label;         // free text ("can 17 torn label")
};

struct Truth {
  std::vector<KnownPart> parts;
};

// Reads and validates a truth file (errors name the file, the part's index and the key).
safe_input::Expected<Truth, safe_input::InputError> load_truth(const std::filesystem::path& file);
// Writes it (what `cell run --write-truth` and the simulator produce); throws on a write failure.
void save_truth(const Truth& truth, const std::filesystem::path& file);

// A run's verdicts against the truth: the same rows for the simulator, footage and a live line.
struct TruthScore {
  std::uint64_t parts_on_belt = 0;
  std::uint64_t defective_on_belt = 0;
  std::uint64_t correct_accepts = 0;
  std::uint64_t correct_rejects = 0;
  std::uint64_t escapes = 0;             // defective parts accepted
  std::uint64_t false_rejects = 0;       // good parts rejected, and rejects of nothing known
  std::uint64_t never_judged = 0;        // known parts with no verdict at all
  std::uint64_t duplicate_verdicts = 0;  // a second verdict for one part
  bool all_right() const { return escapes == 0 && false_rejects == 0 && never_judged == 0 && duplicate_verdicts == 0; }
};

// Where a verdict's part sits on the belt in the truth's frame: by default the event's own belt
// coordinate; the simulator gives its own travel when the cell's differs from it (a configured
// speed that is not the belt's).
using PlaceOf = std::function<double(const PartEvent&)>;

struct JoinedVerdict {
  PartEvent event;
  std::optional<KnownPart> part;  // the known part it is about, if any
};

// Joins each verdict to the known part nearest its centre (within half the part's length) and
// counts. `joined`, when given, receives every verdict with its part.
TruthScore score_against(const Truth& truth, const std::vector<PartEvent>& events, const PlaceOf& place = {},
                         std::vector<JoinedVerdict>* joined = nullptr);

}  // namespace cell::line
