#include "cell/services/plc_link.hpp"

#include "cell/services/cell_faults.hpp"
#include "plc_io/log.hpp"

namespace cell::services {

using namespace line;  // the line's types, as the services speak of them
namespace {

plc_io::RejectReason to_plc(Reason r) {
  switch (r) {
    case Reason::none: return plc_io::RejectReason::none;
    case Reason::no_match: return plc_io::RejectReason::no_match;
    case Reason::low_score: return plc_io::RejectReason::low_score;
    case Reason::defect: return plc_io::RejectReason::defect;
    case Reason::size: return plc_io::RejectReason::size;
    case Reason::not_inspected: return plc_io::RejectReason::not_inspected;
    case Reason::missing_hole: return plc_io::RejectReason::missing_hole;
  }
  return plc_io::RejectReason::none;
}

std::uint32_t u32(std::uint64_t v) { return static_cast<std::uint32_t>(v); }

plc_io::CellCounters to_plc(const Counters& c) {
  plc_io::CellCounters p;
  p.total = u32(c.parts);
  p.accepts = u32(c.accepted);
  p.rejects = u32(c.rejected);
  auto by = [&](Reason r) { return u32(c.rejected_by_reason[static_cast<std::size_t>(r)]); };
  p.no_match = by(Reason::no_match);
  p.low_score = by(Reason::low_score);
  p.defect = by(Reason::defect);
  p.size = by(Reason::size);
  p.not_inspected = by(Reason::not_inspected);
  p.rejects_fired = u32(c.rejects_fired);
  p.rejects_confirmed = u32(c.rejects_confirmed);
  p.confirm_faults = u32(c.rejects_unconfirmed);
  return p;
}

}  // namespace

void PlcLink::carry_over(const CellLoop& loop) { carried_ += loop.counters(); }

void PlcLink::reset_counters(CellLoop& loop) {
  loop.reset_counters();
  carried_ = Counters{};
}

Counters PlcLink::counters(const CellLoop& loop) const {
  Counters total = carried_;
  total += loop.counters();
  return total;
}

PlcLink::LinkState PlcLink::state() const {
  return {online_, watchdog_expired_, server_->stats().open};
}

PlcLink::PlcLink(plc_io::ModbusServerConfig config, const plc_io::Clock& clock)
    : server_(std::make_unique<plc_io::ModbusServer>(std::move(config), clock)) {}

PlcLink::~PlcLink() { stop(); }

plc_io::IoStatus PlcLink::start() { return server_->start(); }
void PlcLink::stop() { server_->stop(); }
std::uint16_t PlcLink::port() const { return server_->port(); }

void PlcLink::add_result(const PartEvent& e) {
  plc_io::InspectionResult r;
  r.sequence = u32(e.sequence);
  r.verdict = e.verdict.accept ? plc_io::Verdict::accept : plc_io::Verdict::reject;
  r.reason = to_plc(e.verdict.reason);
  r.score = static_cast<float>(e.score);
  r.x_mm = static_cast<float>(e.x_mm);
  r.y_mm = static_cast<float>(e.y_mm);
  r.angle_deg = static_cast<float>(e.angle_deg);
  r.processing_time_us = static_cast<std::uint32_t>(e.processing_ms * 1000.0);
  r.belt_at_capture_mm = e.travel_at_capture_mm;
  std::lock_guard lock(results_mutex_);
  pending_.push_back(r);
  last_sequence_ = r.sequence;
}

void PlcLink::set_record_fault(bool active, std::uint32_t occurrences) {
  std::lock_guard lock(results_mutex_);
  record_fault_ = active;
  record_faults_ = occurrences;
}

void PlcLink::set_head(const line::HeadSnapshot& head) {
  std::lock_guard lock(results_mutex_);
  head_ = head;
}

void PlcLink::cycle(CellLoop& loop, double belt_speed_mm_s, bool running) {
  const plc_io::PlcCommands cmd = server_->take_commands();
  online_ = cmd.online_request;
  watchdog_expired_ = cmd.watchdog_expired;
  // The PLC's heartbeat stopped: it hears no verdicts, so the cell goes to its safe state until
  // the heartbeat comes back.
  loop.set_safe_state(cmd.watchdog_expired);
  loop.set_reject_inhibit(cmd.reject_inhibit);
  // Clear fault: the latched field-I/O faults (a jam that persists latches again at its next
  // missing confirmation).
  if (cmd.clear_fault) {
    loop.clear_faults();
    if (clear_fault_) clear_fault_();
  }
  // The counters are zeroed before the snapshot that acknowledges the reset is published; the
  // records' reset is queued in order with the verdicts around it.
  if (cmd.reset_counters) {
    reset_counters(loop);
    if (reset_counters_) reset_counters_();
  }
  if (cmd.belt_speed_mm_s && cmd.belt_speed_mm_s != plc_belt_speed_ && belt_speed_sink_) {
    plc_belt_speed_ = cmd.belt_speed_mm_s;
    belt_speed_sink_(*cmd.belt_speed_mm_s);
  }
  if (cmd.recipe_change) {
    // The switch logs its own outcome, naming who asked (RecipeSwitcher): only a request nobody
    // could act on is logged here. The map shows busy until the outcome is reported.
    if (!request_recipe_) {
      plc_io::logger("plc")->warn("recipe change to {} refused: no recipe switching configured", *cmd.recipe_change);
      server_->report_recipe_change(false);
    } else {
      request_recipe_(*cmd.recipe_change);
    }
  }
  // A failed switch leaves the running recipe in place. Parts already judged keep their verdicts;
  // every part not yet judged, in view or coming, is judged by the new recipe from the next frame.
  if (apply_recipe_) {
    if (const std::optional<bool> switched = apply_recipe_(loop)) server_->report_recipe_change(*switched);
  }
  const int active_recipe = loop.active_recipe_number();
  plc_io::CellSnapshot s;
  s.ready = true;
  s.online = online_;
  s.busy = running;
  s.reject_armed = !cmd.reject_inhibit;
  s.safe_state = loop.in_safe_state();  // the PLC's watchdog (told above), a timing, camera or belt fault
  s.active_recipe = static_cast<std::uint16_t>(active_recipe);
  std::vector<plc_io::InspectionResult> results;
  FaultSources more;
  {
    std::lock_guard lock(results_mutex_);
    results.swap(pending_);
    s.sequence = last_sequence_;
    more = {record_fault_, record_faults_, head_};
  }
  s.head = head_published(more.head);
  const Counters total = counters(loop);
  s.counters = to_plc(total);
  // The PLC watchdog's fault the map sets itself; register 8 shows the first active fault.
  s.faults = cell_faults(loop.faults(), total, more);
  published_faults_ = s.faults;
  published_faults_.set_active(plc_io::FaultCode::plc_watchdog, watchdog_expired_);
  published_head_ = s.head;
  s.belt_speed_mm_s = static_cast<float>(belt_speed_mm_s);
  server_->publish(s, results);
}

}  // namespace cell::services
