#pragma once
// The records as the running line feeds them: the loop's observer (frames, inspections, pulses,
// confirmations) and its event sink's hand-off, the cell events the loop's state shows (faults
// and their recovery, recipe changes), and the pictures. The composition root builds one from the
// line file and hands it each loop; everything it does on the frame thread is a hand-off.
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>

#include "cell/line/cell_loop.hpp"
#include "cell/services/pictures.hpp"
#include "cell/services/records.hpp"
#include "plc_io/clock.hpp"
#include "plc_io/plc_map.hpp"

namespace cell::services {

// The recipe a verdict was judged by, as its record names it.
struct RecipeInfo {
  std::string name;
  int number = 0;
  std::string version;  // recipe_version_of its folder
  std::string method;
};

class LineRecords final : public line::LoopObserver {
 public:
  // Opens the database (throws EventStoreError naming it) and the pictures' folder. `publish` is
  // called on the writer thread with every committed batch's part records.
  LineRecords(const RecordsConfig& config, const StartInfo& start, Records::Publish publish);
  ~LineRecords() override;

  // A loop starts (its clock is the line's clock for its pulses and clips) with this recipe.
  void begin_batch(std::uint32_t batch, const plc_io::Clock& clock, RecipeInfo recipe);
  // The loop has finished: everything it handed over is written before this returns.
  void end_batch();
  // The recipe changed between frames; `who` asked.
  void recipe_changed(RecipeInfo recipe, const std::string& who);
  // Once a cycle on the processing thread, with the cell's fault table (cell_faults: the one the
  // PLC and the HMI see) and whether the loop is in its safe state: a fault's start and its
  // recovery are cell events named as the PLC numbers them, and a fault's start gets a clip. The
  // record fault (8) is not among them: the records tell of their own failed batches.
  void watch(const plc_io::FaultTable& faults, bool safe_state);
  // The event sink's hand-off. Returns the record's number.
  std::uint64_t record(const line::PartEvent& e);

  void on_frame(const camera::Frame& frame) override;
  void on_verdict(const line::PartEvent& e, const camera::Frame* frame, const line::Inspection* inspection) override;
  void on_fired(std::uint64_t part_id, plc_io::TimeNs fired, bool output_took_it) override;
  void on_confirmation(std::uint64_t part_id, bool confirmed, plc_io::TimeNs at) override;

  Records& records() { return *records_; }
  const Pictures* pictures() const { return pictures_.get(); }

 private:
  struct Faults;
  void note_fault(bool now, bool& before, const std::string& what);

  std::unique_ptr<Records> records_;
  std::unique_ptr<Pictures> pictures_;
  std::uint32_t batch_ = 0;
  const plc_io::Clock* clock_ = nullptr;
  RecipeInfo recipe_;
  // What on_verdict saw, for the record the sink hands over next (same thread, same part).
  std::optional<PartView> view_;
  std::unique_ptr<Faults> faults_;
};

}  // namespace cell::services
