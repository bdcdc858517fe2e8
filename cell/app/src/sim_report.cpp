#include "cell/app/sim_report.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include <fmt/format.h>

namespace cell::app {

// The line, as the commands and the composition root speak of it.
using namespace cell::line;
namespace {

const sim::TruthPart* truth_of(const sim::Line& line, const PartEvent& e) {
  // The part's belt coordinate in the simulator's travel: the cell's own travel may differ from it
  // (a configured belt speed that is not the belt's), so it is placed from where it was seen, when.
  const double u_mm = e.x_mm - line.travel_mm(e.capture_time);
  const sim::TruthPart* best = nullptr;
  double best_d = 1e18;
  for (const auto& p : line.truth()) {
    const double d = std::hypot(p.u_mm - u_mm, p.y_mm - e.y_mm);
    if (d < best_d) {
      best_d = d;
      best = &p;
    }
  }
  if (best && best_d > best->length_mm / 2.0) return nullptr;
  return best;
}

void score_arm(const sim::Line& line, const std::set<std::uint64_t>& rejected, RunTable& t) {
  std::set<std::uint64_t> struck;
  double sum = 0, signed_sum = 0;
  for (const auto& s : line.strikes()) {
    ++t.strikes;
    if (!s.part_index || !rejected.contains(*s.part_index)) {
      ++t.strikes_on_wrong_part;
      continue;
    }
    ++t.strikes_on_rejected_part;
    struck.insert(*s.part_index);
    if (std::abs(s.position_error_mm) > t.strike_tolerance_mm) ++t.strikes_outside_tolerance;
    sum += std::abs(s.position_error_mm);
    signed_sum += s.position_error_mm;
    t.reject_error_max_mm = std::max(t.reject_error_max_mm, std::abs(s.position_error_mm));
  }
  if (t.strikes_on_rejected_part) {
    t.reject_error_mean_mm = sum / static_cast<double>(t.strikes_on_rejected_part);
    t.reject_error_bias_mm = signed_sum / static_cast<double>(t.strikes_on_rejected_part);
  }
  for (auto idx : rejected) {
    if (!struck.contains(idx)) ++t.rejected_not_struck;
  }
}

}  // namespace

RunTable score_run(const sim::Line& line, const std::vector<PartEvent>& events,
                   const Counters& counters, std::vector<JudgedPart>* judged, double strike_tolerance_mm) {
  RunTable t;
  t.strike_tolerance_mm = strike_tolerance_mm;
  t.product = sim::to_string(line.config().product);
  t.belt_speed_mm_s = line.config().belt_speed_mm_s;
  t.frame_rate_hz = line.frame_rate_hz();
  t.counters = counters;
  t.parts_on_belt = line.truth().size();
  for (const auto& p : line.truth()) t.defective_on_belt += p.defective() ? 1 : 0;

  std::map<std::uint64_t, const PartEvent*> verdict_of;  // truth index -> first verdict
  std::set<std::uint64_t> rejected;
  for (const PartEvent& e : events) {
    const sim::TruthPart* truth = truth_of(line, e);
    if (judged) judged->push_back({e, truth ? std::optional(*truth) : std::nullopt});
    if (!truth) {
      // A verdict about nothing real: counts against the cell as a false reject if it rejected.
      if (!e.verdict.accept) ++t.false_rejects;
      continue;
    }
    if (verdict_of.contains(truth->index)) {
      ++t.duplicate_verdicts;
      continue;
    }
    verdict_of[truth->index] = &e;
    if (!e.verdict.accept) rejected.insert(truth->index);
    if (truth->defective()) {
      e.verdict.accept ? ++t.escapes : ++t.correct_rejects;
    } else {
      e.verdict.accept ? ++t.correct_accepts : ++t.false_rejects;
    }
  }
  t.never_judged = t.parts_on_belt - verdict_of.size();
  score_arm(line, rejected, t);
  return t;
}

RunTable sum_tables(const std::vector<RunTable>& tables) {
  RunTable s;
  s.product = "total";
  double error_sum = 0, bias_sum = 0;
  for (const auto& t : tables) {
    s.counters += t.counters;
    s.timing += t.timing;
    s.strike_tolerance_mm = t.strike_tolerance_mm;
    s.strikes_outside_tolerance += t.strikes_outside_tolerance;
    bias_sum += t.reject_error_bias_mm * static_cast<double>(t.strikes_on_rejected_part);
    // One camera for the run: the total shows its highest rate (products may differ).
    s.frame_rate_hz = std::max(s.frame_rate_hz, t.frame_rate_hz);
    s.parts_on_belt += t.parts_on_belt;
    s.defective_on_belt += t.defective_on_belt;
    s.correct_accepts += t.correct_accepts;
    s.correct_rejects += t.correct_rejects;
    s.escapes += t.escapes;
    s.false_rejects += t.false_rejects;
    s.never_judged += t.never_judged;
    s.duplicate_verdicts += t.duplicate_verdicts;
    s.strikes += t.strikes;
    s.strikes_on_rejected_part += t.strikes_on_rejected_part;
    s.strikes_on_wrong_part += t.strikes_on_wrong_part;
    s.rejected_not_struck += t.rejected_not_struck;
    error_sum += t.reject_error_mean_mm * static_cast<double>(t.strikes_on_rejected_part);
    s.reject_error_max_mm = std::max(s.reject_error_max_mm, t.reject_error_max_mm);
    s.belt_speed_mm_s = t.belt_speed_mm_s;
  }
  if (s.strikes_on_rejected_part) {
    s.reject_error_mean_mm = error_sum / static_cast<double>(s.strikes_on_rejected_part);
    s.reject_error_bias_mm = bias_sum / static_cast<double>(s.strikes_on_rejected_part);
  }
  return s;
}

nlohmann::json distribution_json(const Distribution& d) {
  return {{"count", d.count()}, {"p50", d.percentile(50)}, {"p99", d.percentile(99)}, {"max", d.max()}};
}

nlohmann::json to_json(const RunTable& t) {
  nlohmann::json by_reason;
  for (std::size_t i = 1; i < kReasonCount; ++i) {
    by_reason[to_string(static_cast<Reason>(i))] = t.counters.rejected_by_reason[i];
  }
  return {
      {"product", t.product},
      {"belt_speed_mm_s", t.belt_speed_mm_s},
      {"frame_rate_hz", t.frame_rate_hz},
      {"frames", t.counters.frames},
      {"camera_faults", t.counters.camera_faults},
      {"parts_seen", t.counters.parts},
      {"accepted", t.counters.accepted},
      {"rejected", t.counters.rejected},
      {"rejected_by_reason", by_reason},
      {"rejects_fired", t.counters.rejects_fired},
      {"rejects_confirmed", t.counters.rejects_confirmed},
      {"rejects_unconfirmed", t.counters.rejects_unconfirmed},
      {"reject_output_faults", t.counters.reject_output_faults},
      {"reject_fire_lateness_max_ms", t.counters.max_fire_lateness_ms},
      {"rejects_too_late", t.counters.rejects_too_late},
      {"spurious_tracks", t.counters.spurious_tracks},
      {"parts_on_belt", t.parts_on_belt},
      {"defective_on_belt", t.defective_on_belt},
      {"correct_accepts", t.correct_accepts},
      {"correct_rejects", t.correct_rejects},
      {"escapes", t.escapes},
      {"false_rejects", t.false_rejects},
      {"never_judged", t.never_judged},
      {"duplicate_verdicts", t.duplicate_verdicts},
      {"strikes", t.strikes},
      {"strikes_on_rejected_part", t.strikes_on_rejected_part},
      {"strikes_on_wrong_part", t.strikes_on_wrong_part},
      {"rejected_not_struck", t.rejected_not_struck},
      {"reject_error_mean_mm", t.reject_error_mean_mm},
      {"reject_error_max_mm", t.reject_error_max_mm},
      {"reject_error_bias_mm", t.reject_error_bias_mm},
      {"strike_tolerance_mm", t.strike_tolerance_mm},
      {"strikes_outside_tolerance", t.strikes_outside_tolerance},
      {"frames_dropped", t.counters.frames_dropped},
      {"frames_late", t.counters.frames_late},
      {"pulses_late", t.counters.pulses_late},
      {"timing_faults", t.counters.timing_faults},
      {"safe_state_rejects", t.counters.safe_state_rejects},
      {"frame_lag_ms", distribution_json(t.timing.frame_lag)},
      {"verdict_lag_ms", distribution_json(t.timing.verdict_lag)},
      {"fire_lateness_ms", distribution_json(t.timing.fire_lateness)},
      {"all_right", t.all_right()},
  };
}

nlohmann::json event_json(const JudgedPart& p) {
  const PartEvent& e = p.event;
  nlohmann::json j = {
      {"seq", e.sequence},
      {"part_id", e.part_id},
      {"capture_time_s", plc_io::s_from_ns(e.capture_time)},
      {"belt_travel_mm", e.travel_at_capture_mm},
      {"belt_u_mm", e.belt_u_mm},
      {"lead_u_mm", e.lead_u_mm},
      {"x_mm", e.x_mm},
      {"y_mm", e.y_mm},
      {"verdict", e.verdict.accept ? "accept" : "reject"},
      {"reason", to_string(e.verdict.reason)},
      {"score", e.score},
      {"angle_deg", e.angle_deg},
      {"size_along_mm", e.size_along_mm},
      {"size_across_mm", e.size_across_mm},
      {"defects", e.defect_count},
      {"defect_area_mm2", e.defect_area_mm2},
      {"processing_ms", e.processing_ms},
      {"reject_scheduled", e.reject_scheduled},
  };
  if (p.truth) {
    j["truth"] = {{"index", p.truth->index},
                  {"defect", sim::to_string(p.truth->look.defect)},
                  {"u_mm", p.truth->u_mm},
                  {"y_mm", p.truth->y_mm},
                  {"angle_deg", p.truth->look.angle_deg}};
  } else {
    j["truth"] = nullptr;
  }
  return j;
}

std::string format_tables(const std::vector<RunTable>& tables) {
  std::vector<RunTable> cols = tables;
  if (tables.size() > 1) cols.push_back(sum_tables(tables));
  std::string out;
  auto row = [&](const std::string& label, auto value_of) {
    out += fmt::format("{:<34}", label);
    for (const auto& t : cols) out += fmt::format("{:>12}", value_of(t));
    out += '\n';
  };
  auto num = [](std::uint64_t v) { return fmt::format("{}", v); };
  row("", [](const RunTable& t) { return t.product; });
  row("belt speed (mm/s)", [](const RunTable& t) { return fmt::format("{:g}", t.belt_speed_mm_s); });
  row("frames", [&](const RunTable& t) { return num(t.counters.frames); });
  row("parts seen (verdicts)", [&](const RunTable& t) { return num(t.counters.parts); });
  row("  accepted", [&](const RunTable& t) { return num(t.counters.accepted); });
  row("  rejected", [&](const RunTable& t) { return num(t.counters.rejected); });
  for (std::size_t i = 1; i < kReasonCount; ++i) {
    row(fmt::format("    {}", to_string(static_cast<Reason>(i))),
        [&](const RunTable& t) { return num(t.counters.rejected_by_reason[i]); });
  }
  row("against the truth: parts on belt", [&](const RunTable& t) { return num(t.parts_on_belt); });
  row("  defective on belt", [&](const RunTable& t) { return num(t.defective_on_belt); });
  row("  correct accepts", [&](const RunTable& t) { return num(t.correct_accepts); });
  row("  correct rejects", [&](const RunTable& t) { return num(t.correct_rejects); });
  row("  escapes (defective accepted)", [&](const RunTable& t) { return num(t.escapes); });
  row("  false rejects", [&](const RunTable& t) { return num(t.false_rejects); });
  row("  parts never judged", [&](const RunTable& t) { return num(t.never_judged); });
  row("  duplicate verdicts", [&](const RunTable& t) { return num(t.duplicate_verdicts); });
  row("reject pulses fired", [&](const RunTable& t) { return num(t.counters.rejects_fired); });
  row("  confirmed", [&](const RunTable& t) { return num(t.counters.rejects_confirmed); });
  row("  not confirmed (confirm fault)", [&](const RunTable& t) { return num(t.counters.rejects_unconfirmed); });
  row("reject arm: strikes", [&](const RunTable& t) { return num(t.strikes); });
  row("  on the rejected part", [&](const RunTable& t) { return num(t.strikes_on_rejected_part); });
  row("  on a wrong part or nothing", [&](const RunTable& t) { return num(t.strikes_on_wrong_part); });
  row("  rejected but not struck", [&](const RunTable& t) { return num(t.rejected_not_struck); });
  row("  position error mean (mm)", [](const RunTable& t) { return fmt::format("{:.3f}", t.reject_error_mean_mm); });
  row("  position error max (mm)", [](const RunTable& t) { return fmt::format("{:.3f}", t.reject_error_max_mm); });
  row("  outside tolerance", [&](const RunTable& t) { return num(t.strikes_outside_tolerance); });
  auto ms = [](double v) { return fmt::format("{:.2f}", v); };
  row("loop: frame lag p50 (ms)", [&](const RunTable& t) { return ms(t.timing.frame_lag.percentile(50)); });
  row("  frame lag p99 (ms)", [&](const RunTable& t) { return ms(t.timing.frame_lag.percentile(99)); });
  row("  frame lag max (ms)", [&](const RunTable& t) { return ms(t.timing.frame_lag.max()); });
  row("  exposure to verdict p50 (ms)", [&](const RunTable& t) { return ms(t.timing.verdict_lag.percentile(50)); });
  row("  exposure to verdict p99 (ms)", [&](const RunTable& t) { return ms(t.timing.verdict_lag.percentile(99)); });
  row("  exposure to verdict max (ms)", [&](const RunTable& t) { return ms(t.timing.verdict_lag.max()); });
  row("  pulse lateness p99 (ms)", [&](const RunTable& t) { return ms(t.timing.fire_lateness.percentile(99)); });
  row("  pulse lateness max (ms)", [&](const RunTable& t) { return ms(t.timing.fire_lateness.max()); });
  row("  frames dropped", [&](const RunTable& t) { return num(t.counters.frames_dropped); });
  row("  frames late", [&](const RunTable& t) { return num(t.counters.frames_late); });
  row("  pulses late", [&](const RunTable& t) { return num(t.counters.pulses_late); });
  row("  timing faults (safe state)", [&](const RunTable& t) { return num(t.counters.timing_faults); });
  return out;
}

}  // namespace cell::app
