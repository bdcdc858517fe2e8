#pragma once
// The pan/tilt head of a batch, as the line file's head section names it: the driver (or the
// simulator's head) behind plc_io::PanTiltHead and the follower that drives it each cycle.
#include <memory>

#include "cell/app/line_file.hpp"
#include "cell/line/head_follow.hpp"
#include "cell/sim/line.hpp"
#include "cell/sim/twins.hpp"

namespace cell::app {

struct HeadDevices {
  std::unique_ptr<plc_io::PanTiltHead> head;
  std::unique_ptr<line::HeadFollower> follower;
  void close() {
    if (head) head->close();
  }
};

// The head's geometry: the calibration's, else the line file's down-looking head.
calibration::HeadGeometry head_geometry_of(const LineConfig& c);

// Nothing when the head's kind is none. A head that does not open is logged (logger "head") and
// left in its fault: the cell inspects without it. `line`: the batch's simulated line, or null.
HeadDevices make_head(const LineConfig& c, sim::Line* line, const sim::SimFaults& faults);

// The simulated line's upstream part sensor, for the inspection camera on the head: the belt
// travel at which the next part still upstream of the trigger line (trigger_x_mm) has its leading
// edge at the view's upstream edge (view_entry_x_mm, at home).
line::NextEntry truth_next_entry(const sim::Line& line, double view_entry_x_mm, double trigger_x_mm);

// The simulated head the simulated camera renders from, when the inspection camera is on it.
sim::SimPanTiltHead* inspection_sim_head(const LineConfig& c, HeadDevices& d);

}  // namespace cell::app
