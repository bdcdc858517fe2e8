#include "cell/line/report.hpp"

#include <algorithm>
#include <functional>

#include <fmt/format.h>

namespace cell::line {
namespace {

nlohmann::json distribution_json(const Distribution& d) {
  return {{"count", d.count()}, {"p50", d.percentile(50)}, {"p99", d.percentile(99)}, {"max", d.max()}};
}

TruthScore& operator+=(TruthScore& s, const TruthScore& t) {
  s.parts_on_belt += t.parts_on_belt;
  s.defective_on_belt += t.defective_on_belt;
  s.correct_accepts += t.correct_accepts;
  s.correct_rejects += t.correct_rejects;
  s.escapes += t.escapes;
  s.false_rejects += t.false_rejects;
  s.never_judged += t.never_judged;
  s.duplicate_verdicts += t.duplicate_verdicts;
  return s;
}

}  // namespace

ArmScore& ArmScore::operator+=(const ArmScore& o) {
  const double n = static_cast<double>(strikes_on_rejected_part), m = static_cast<double>(o.strikes_on_rejected_part);
  if (n + m > 0) {
    error_mean_mm = (error_mean_mm * n + o.error_mean_mm * m) / (n + m);
    error_bias_mm = (error_bias_mm * n + o.error_bias_mm * m) / (n + m);
  }
  strikes += o.strikes;
  strikes_on_rejected_part += o.strikes_on_rejected_part;
  strikes_on_wrong_part += o.strikes_on_wrong_part;
  rejected_not_struck += o.rejected_not_struck;
  strikes_outside_tolerance += o.strikes_outside_tolerance;
  error_max_mm = std::max(error_max_mm, o.error_max_mm);
  return *this;
}

RunTable sum_tables(const std::vector<RunTable>& tables) {
  RunTable s;
  s.label = "total";
  for (const RunTable& t : tables) {
    s.counters += t.counters;
    s.timing += t.timing;
    s.strike_tolerance_mm = t.strike_tolerance_mm;
    s.belt_speed_mm_s = t.belt_speed_mm_s;
    // One camera for the run: the total shows its highest rate (products may differ).
    s.frame_rate_hz = std::max(s.frame_rate_hz, t.frame_rate_hz);
    if (t.truth) {
      if (!s.truth) s.truth = TruthScore{};
      *s.truth += *t.truth;
    }
    if (t.arm) {
      if (!s.arm) s.arm = ArmScore{};
      *s.arm += *t.arm;
    }
    if (t.head) {
      if (!s.head) s.head = HeadReport{};
      *s.head += *t.head;
    }
  }
  return s;
}

nlohmann::json to_json(const RunTable& t) {
  nlohmann::json by_reason;
  for (std::size_t i = 1; i < kReasonCount; ++i) by_reason[to_string(static_cast<Reason>(i))] = t.counters.rejected_by_reason[i];
  const Counters& c = t.counters;
  nlohmann::json j = {
      {"product", t.label},
      {"belt_speed_mm_s", t.belt_speed_mm_s},
      {"frame_rate_hz", t.frame_rate_hz},
      {"frames", c.frames},
      {"camera_faults", c.camera_faults},
      {"frames_corrupt", c.frames_corrupt},
      {"belt_faults", c.belt_faults},
      {"parts_seen", c.parts},
      {"accepted", c.accepted},
      {"rejected", c.rejected},
      {"rejected_by_reason", by_reason},
      {"rejects_fired", c.rejects_fired},
      {"rejects_confirmed", c.rejects_confirmed},
      {"rejects_unconfirmed", c.rejects_unconfirmed},
      {"reject_output_faults", c.reject_output_faults},
      {"reject_fire_lateness_max_ms", c.max_fire_lateness_ms},
      {"rejects_too_late", c.rejects_too_late},
      {"spurious_tracks", c.spurious_tracks},
      {"parts_lost", c.parts_lost},
      {"record_faults", c.record_faults},
      {"frames_dropped", c.frames_dropped},
      {"frames_late", c.frames_late},
      {"pulses_late", c.pulses_late},
      {"timing_faults", c.timing_faults},
      {"safe_state_rejects", c.safe_state_rejects},
      {"frames_away", c.frames_away},
      {"unjudged_while_away", c.unjudged_while_away},
      {"parts_seen_away", c.parts_seen_away},
      {"frame_lag_ms", distribution_json(t.timing.frame_lag)},
      {"verdict_lag_ms", distribution_json(t.timing.verdict_lag)},
      {"fire_lateness_ms", distribution_json(t.timing.fire_lateness)},
      {"processing_ms", distribution_json(t.timing.processing)},
      {"strike_tolerance_mm", t.strike_tolerance_mm},
      {"all_right", t.all_right()},
  };
  if (t.truth) {
    const TruthScore& s = *t.truth;
    j.update({{"parts_on_belt", s.parts_on_belt}, {"defective_on_belt", s.defective_on_belt},
              {"correct_accepts", s.correct_accepts}, {"correct_rejects", s.correct_rejects}, {"escapes", s.escapes},
              {"false_rejects", s.false_rejects}, {"never_judged", s.never_judged},
              {"duplicate_verdicts", s.duplicate_verdicts}});
  }
  if (t.arm) {
    const ArmScore& a = *t.arm;
    j.update({{"strikes", a.strikes}, {"strikes_on_rejected_part", a.strikes_on_rejected_part},
              {"strikes_on_wrong_part", a.strikes_on_wrong_part}, {"rejected_not_struck", a.rejected_not_struck},
              {"strikes_outside_tolerance", a.strikes_outside_tolerance}, {"reject_error_mean_mm", a.error_mean_mm},
              {"reject_error_max_mm", a.error_max_mm}, {"reject_error_bias_mm", a.error_bias_mm}});
  }
  if (t.head) {
    const HeadReport& h = *t.head;
    j["head"] = {{"law", h.law},
                 {"arrangement", h.arrangement},
                 {"follows", h.aim.follows},
                 {"follow_s", h.aim.follow_s},
                 {"tracking_error_rms_px", h.aim.error_rms_px()},
                 {"tracking_error_max_px", h.aim.error_max_px},
                 {"inside_tolerance_share", h.aim.inside_share()},
                 {"followed_to_end_of_reach", h.aim.followed_to_end_of_reach},
                 {"ended_for_inspection", h.aim.ended_for_inspection},
                 {"lost", h.aim.lost},
                 {"following_at_end", h.following_at_end},
                 {"sightings", h.sightings},
                 {"faults", h.faults},
                 {"commands_refused", h.commands_refused}};
  }
  return j;
}

nlohmann::json event_json(const PartEvent& e, const std::optional<KnownPart>& part, bool scored) {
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
  if (!scored) return j;
  if (part) {
    j["truth"] = {{"index", part->index}, {"good", part->good}, {"label", part->label}, {"u_mm", part->u_mm},
                  {"y_mm", part->y_mm}};
  } else {
    j["truth"] = nullptr;
  }
  return j;
}

std::string format_tables(const std::vector<RunTable>& tables) {
  std::vector<RunTable> cols = tables;
  if (tables.size() > 1) cols.push_back(sum_tables(tables));
  const bool truth = std::any_of(cols.begin(), cols.end(), [](const RunTable& t) { return t.truth.has_value(); });
  const bool arm = std::any_of(cols.begin(), cols.end(), [](const RunTable& t) { return t.arm.has_value(); });
  const bool head = std::any_of(cols.begin(), cols.end(), [](const RunTable& t) { return t.head.has_value(); });
  std::string out;
  auto row = [&](const std::string& label, const std::function<std::string(const RunTable&)>& value_of) {
    out += fmt::format("{:<34}", label);
    for (const auto& t : cols) out += fmt::format("{:>12}", value_of(t));
    out += '\n';
  };
  auto num = [](std::uint64_t v) { return fmt::format("{}", v); };
  auto ms = [](double v) { return fmt::format("{:.2f}", v); };
  auto of_truth = [&](std::uint64_t TruthScore::*field) {
    return [&, field](const RunTable& t) { return t.truth ? num((*t.truth).*field) : std::string("-"); };
  };
  auto of_arm = [&](std::uint64_t ArmScore::*field) {
    return [&, field](const RunTable& t) { return t.arm ? num((*t.arm).*field) : std::string("-"); };
  };
  row("", [](const RunTable& t) { return t.label; });
  row("belt speed (mm/s)", [](const RunTable& t) { return fmt::format("{:g}", t.belt_speed_mm_s); });
  row("frames", [&](const RunTable& t) { return num(t.counters.frames); });
  row("parts seen (verdicts)", [&](const RunTable& t) { return num(t.counters.parts); });
  row("  accepted", [&](const RunTable& t) { return num(t.counters.accepted); });
  row("  rejected", [&](const RunTable& t) { return num(t.counters.rejected); });
  for (std::size_t i = 1; i < kReasonCount; ++i)
    row(fmt::format("    {}", to_string(static_cast<Reason>(i))),
        [&, i](const RunTable& t) { return num(t.counters.rejected_by_reason[i]); });
  if (truth) {
    row("against the truth: parts on belt", of_truth(&TruthScore::parts_on_belt));
    row("  defective on belt", of_truth(&TruthScore::defective_on_belt));
    row("  correct accepts", of_truth(&TruthScore::correct_accepts));
    row("  correct rejects", of_truth(&TruthScore::correct_rejects));
    row("  escapes (defective accepted)", of_truth(&TruthScore::escapes));
    row("  false rejects", of_truth(&TruthScore::false_rejects));
    row("  parts never judged", of_truth(&TruthScore::never_judged));
    row("  duplicate verdicts", of_truth(&TruthScore::duplicate_verdicts));
  }
  row("reject pulses fired", [&](const RunTable& t) { return num(t.counters.rejects_fired); });
  row("  confirmed", [&](const RunTable& t) { return num(t.counters.rejects_confirmed); });
  row("  not confirmed (confirm fault)", [&](const RunTable& t) { return num(t.counters.rejects_unconfirmed); });
  if (arm) {
    row("reject arm: strikes", of_arm(&ArmScore::strikes));
    row("  on the rejected part", of_arm(&ArmScore::strikes_on_rejected_part));
    row("  on a wrong part or nothing", of_arm(&ArmScore::strikes_on_wrong_part));
    row("  rejected but not struck", of_arm(&ArmScore::rejected_not_struck));
    row("  position error mean (mm)", [](const RunTable& t) { return t.arm ? fmt::format("{:.3f}", t.arm->error_mean_mm) : "-"; });
    row("  position error max (mm)", [](const RunTable& t) { return t.arm ? fmt::format("{:.3f}", t.arm->error_max_mm) : "-"; });
    row("  outside tolerance", of_arm(&ArmScore::strikes_outside_tolerance));
  }
  if (head) {
    auto of_head = [](const std::function<std::string(const HeadReport&)>& f) {
      return [f](const RunTable& t) { return t.head ? f(*t.head) : std::string("-"); };
    };
    row("head: law", of_head([](const HeadReport& h) { return h.law; }));
    row("  follows", of_head([&](const HeadReport& h) { return num(h.aim.follows); }));
    row("  time following (s)", of_head([](const HeadReport& h) { return fmt::format("{:.2f}", h.aim.follow_s); }));
    row("  error from centre rms (px)", of_head([](const HeadReport& h) { return fmt::format("{:.1f}", h.aim.error_rms_px()); }));
    row("  error from centre max (px)", of_head([](const HeadReport& h) { return fmt::format("{:.1f}", h.aim.error_max_px); }));
    row("  inside tolerance area (%)", of_head([](const HeadReport& h) { return fmt::format("{:.1f}", 100.0 * h.aim.inside_share()); }));
    row("  followed to end of reach", of_head([&](const HeadReport& h) { return num(h.aim.followed_to_end_of_reach); }));
    row("  ended for inspection", of_head([&](const HeadReport& h) { return num(h.aim.ended_for_inspection); }));
    row("  lost", of_head([&](const HeadReport& h) { return num(h.aim.lost); }));
    row("  still following at the end", of_head([&](const HeadReport& h) { return num(h.following_at_end); }));
    row("  head faults", of_head([&](const HeadReport& h) { return num(h.faults); }));
    row("  frames away (not inspected)", [&](const RunTable& t) { return t.head ? num(t.counters.frames_away) : "-"; });
    row("  unjudged while away", [&](const RunTable& t) { return t.head ? num(t.counters.unjudged_while_away) : "-"; });
    row("  parts seen while away", [&](const RunTable& t) { return t.head ? num(t.counters.parts_seen_away) : "-"; });
  }
  row("camera faults (safe state)", [&](const RunTable& t) { return num(t.counters.camera_faults); });
  row("  frames incomplete (dropped)", [&](const RunTable& t) { return num(t.counters.frames_corrupt); });
  row("belt faults (failed reads)", [&](const RunTable& t) { return num(t.counters.belt_faults); });
  row("loop: frame lag p50 (ms)", [&](const RunTable& t) { return ms(t.timing.frame_lag.percentile(50)); });
  row("  frame lag p99 (ms)", [&](const RunTable& t) { return ms(t.timing.frame_lag.percentile(99)); });
  row("  frame lag max (ms)", [&](const RunTable& t) { return ms(t.timing.frame_lag.max()); });
  row("  exposure to verdict p50 (ms)", [&](const RunTable& t) { return ms(t.timing.verdict_lag.percentile(50)); });
  row("  exposure to verdict p99 (ms)", [&](const RunTable& t) { return ms(t.timing.verdict_lag.percentile(99)); });
  row("  exposure to verdict max (ms)", [&](const RunTable& t) { return ms(t.timing.verdict_lag.max()); });
  row("  frame processing p50 (ms)", [&](const RunTable& t) { return ms(t.timing.processing.percentile(50)); });
  row("  frame processing p99 (ms)", [&](const RunTable& t) { return ms(t.timing.processing.percentile(99)); });
  row("  pulse lateness p99 (ms)", [&](const RunTable& t) { return ms(t.timing.fire_lateness.percentile(99)); });
  row("  pulse lateness max (ms)", [&](const RunTable& t) { return ms(t.timing.fire_lateness.max()); });
  row("  frames dropped", [&](const RunTable& t) { return num(t.counters.frames_dropped); });
  row("  frames late", [&](const RunTable& t) { return num(t.counters.frames_late); });
  row("  pulses late", [&](const RunTable& t) { return num(t.counters.pulses_late); });
  row("  timing faults (safe state)", [&](const RunTable& t) { return num(t.counters.timing_faults); });
  return out;
}

}  // namespace cell::line
