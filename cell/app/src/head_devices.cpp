#include "head_devices.hpp"

#include <cmath>
#include <limits>
#include <map>

#include "plc_io/log.hpp"

namespace cell::app {
namespace {

std::unique_ptr<plc_io::PanTiltHead> driver_of(const LineConfig& c, const calibration::HeadGeometry& g,
                                               const sim::SimFaults& faults) {
  const HeadConfig& h = c.head;
  switch (h.kind) {
    case HeadKind::sim: {
      sim::SimHeadConfig s;
      s.limits = h.aim.limits;
      s.lag_ms = h.sim_lag_ms;
      s.start = h.aim.home;
      s.silent_from_s = faults.head_silent_from_s;
      s.silent_for_s = faults.head_silent_for_s;
      return std::make_unique<sim::SimPanTiltHead>(s, g);
    }
    case HeadKind::pelco_d: {
      plc_io::PelcoDConfig d = h.pelco_d;
      d.limits = h.aim.limits;
      return std::make_unique<plc_io::PelcoDHead>(d);
    }
    case HeadKind::maestro: {
      plc_io::MaestroConfig d = h.maestro;
      d.limits = h.aim.limits;
      d.park = h.aim.home;
      return std::make_unique<plc_io::MaestroHead>(d);
    }
    case HeadKind::pwm: {
      plc_io::PwmServoConfig d = h.pwm;
      d.limits = h.aim.limits;
      d.park = h.aim.home;
      return std::make_unique<plc_io::PwmServoHead>(d);
    }
    case HeadKind::none: break;
  }
  return nullptr;
}

// The simulated line has no second rendered view: the head camera's sighting of the followed
// part is the simulator's truth (the real part nearest the verdict's belt coordinate) projected
// through the head geometry at the head's true pose at the exposure.
line::HeadSighting truth_sighting(sim::Line& line, sim::SimPanTiltHead& head, const calibration::HeadGeometry& g,
                                  cv::Size frame) {
  auto model = std::make_shared<calibration::HeadModel>(g);
  auto known = std::make_shared<std::map<std::uint64_t, std::size_t>>();  // verdict seq -> truth part
  return [&line, &head, model, known, frame](const tracking::AimPart& p, plc_io::TimeNs t) -> std::optional<tracking::AimSighting> {
    auto it = known->find(p.seq);
    if (it == known->end()) {
      std::size_t best = 0;
      double best_d = std::numeric_limits<double>::infinity();
      for (std::size_t i = 0; i < line.truth().size(); ++i) {
        const double d = std::hypot(line.truth()[i].u_mm - p.u_mm, line.truth()[i].y_mm - p.y_mm);
        if (d < best_d) best_d = d, best = i;
      }
      if (best_d > std::max(p.length_mm, 5.0)) return std::nullopt;  // no real part there
      it = known->emplace(p.seq, best).first;
    }
    const sim::TruthPart& part = line.truth()[it->second];
    const plc_io::PanTiltPose pose = head.true_pose(t);
    const auto px = model->to_pixel(model->pose(pose.pan_deg, pose.tilt_deg), {part.u_mm + line.travel_mm(t), part.y_mm});
    if (!px || px->x < 0 || px->y < 0 || px->x >= frame.width || px->y >= frame.height) return std::nullopt;
    return tracking::AimSighting{p.seq, px->x, px->y};
  };
}

}  // namespace

calibration::HeadGeometry head_geometry_of(const LineConfig& c) {
  if (c.calibration && c.calibration->head.present) return c.calibration->head;
  const HeadConfig& h = c.head;
  return calibration::down_looking_head(h.focal_px, h.focal_px, h.aim.image_width_px / 2.0, h.aim.image_height_px / 2.0,
                                        h.pivot_height_mm, h.camera_below_pivot_mm);
}

line::NextEntry truth_next_entry(const sim::Line& line, double view_entry_x_mm, double trigger_x_mm) {
  return [&line, view_entry_x_mm, trigger_x_mm](double travel_mm) -> std::optional<double> {
    std::optional<double> next;
    for (const sim::TruthPart& p : line.truth()) {
      if (p.u_mm + travel_mm >= trigger_x_mm) continue;  // judged by now, or waited for in view
      const double entry = view_entry_x_mm - p.leading_edge_u_mm();
      next = std::min(next.value_or(entry), entry);
    }
    return next;
  };
}

sim::SimPanTiltHead* inspection_sim_head(const LineConfig& c, HeadDevices& d) {
  if (!d.head || c.head.kind != HeadKind::sim || c.head.aim.arrangement != tracking::Arrangement::inspection_on_head)
    return nullptr;
  return static_cast<sim::SimPanTiltHead*>(d.head.get());
}

HeadDevices make_head(const LineConfig& c, sim::Line* line, const sim::SimFaults& faults) {
  HeadDevices d;
  if (c.head.kind == HeadKind::none) return d;
  const calibration::HeadGeometry g = head_geometry_of(c);
  d.head = driver_of(c, g, faults);
  if (const plc_io::IoStatus st = d.head->open(); !st.ok())
    plc_io::logger("head")->error("head '{}' did not open: {}; the cell inspects without it", d.head->name(), st.message);
  tracking::AimConfig aim = c.head.aim;
  aim.limits = d.head->limits();  // a servo head's, narrowed to what its servos reach
  line::HeadSighting sighting;
  if (c.head.kind == HeadKind::sim && line != nullptr)
    sighting = truth_sighting(*line, static_cast<sim::SimPanTiltHead&>(*d.head), g,
                              cv::Size(aim.image_width_px, aim.image_height_px));
  d.follower = std::make_unique<line::HeadFollower>(*d.head, aim, g, std::move(sighting));
  return d;
}

}  // namespace cell::app
