#include "cell/sim/scoring.hpp"

#include <cmath>
#include <set>

#include <fmt/format.h>

namespace cell::sim {

line::Truth truth_of(const Line& l) {
  line::Truth t;
  for (const TruthPart& p : l.truth()) {
    line::KnownPart k;
    k.index = p.index;
    k.u_mm = p.u_mm;
    k.y_mm = p.y_mm;
    k.length_mm = p.length_mm;
    k.good = !p.defective();
    k.label = fmt::format("{} {} {}", to_string(p.look.product), p.index, to_string(p.look.defect));
    t.parts.push_back(std::move(k));
  }
  return t;
}

line::PlaceOf place_on(const Line& l) {
  return [&l](const line::PartEvent& e) { return e.x_mm - l.travel_mm(e.capture_time); };
}

line::ArmScore arm_score(const Line& l, const std::vector<line::JoinedVerdict>& verdicts, double tolerance_mm) {
  std::set<std::uint64_t> rejected, seen;
  for (const line::JoinedVerdict& v : verdicts) {
    if (!v.part || !seen.insert(v.part->index).second) continue;  // the first verdict counts
    if (!v.event.verdict.accept) rejected.insert(v.part->index);
  }
  line::ArmScore a;
  std::set<std::uint64_t> struck;
  double sum = 0, signed_sum = 0;
  for (const ArmStrike& s : l.strikes()) {
    ++a.strikes;
    if (!s.part_index || !rejected.contains(*s.part_index)) {
      ++a.strikes_on_wrong_part;
      continue;
    }
    ++a.strikes_on_rejected_part;
    struck.insert(*s.part_index);
    if (std::abs(s.position_error_mm) > tolerance_mm) ++a.strikes_outside_tolerance;
    sum += std::abs(s.position_error_mm);
    signed_sum += s.position_error_mm;
    a.error_max_mm = std::max(a.error_max_mm, std::abs(s.position_error_mm));
  }
  if (a.strikes_on_rejected_part) {
    a.error_mean_mm = sum / static_cast<double>(a.strikes_on_rejected_part);
    a.error_bias_mm = signed_sum / static_cast<double>(a.strikes_on_rejected_part);
  }
  for (const std::uint64_t idx : rejected)
    if (!struck.contains(idx)) ++a.rejected_not_struck;
  return a;
}

}  // namespace cell::sim
