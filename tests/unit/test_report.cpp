// The run table's total over several runs (products in turn): counts add, and the figures that
// are not counts are carried, not left at 0: the camera's frame rate (the highest of the runs) and
// the arm's mean and signed errors (weighted by the strikes each run scored).
#include <doctest/doctest.h>

#include "cell/line/report.hpp"

using namespace cell::line;

namespace {

RunTable run(const char* label, double frame_rate_hz, std::uint64_t strikes, double mean_mm, double bias_mm,
             double max_mm) {
  RunTable t;
  t.label = label;
  t.frame_rate_hz = frame_rate_hz;
  t.belt_speed_mm_s = 400.0;
  t.counters.parts = strikes + 1;
  ArmScore a;
  a.strikes = a.strikes_on_rejected_part = strikes;
  a.error_mean_mm = mean_mm;
  a.error_bias_mm = bias_mm;
  a.error_max_mm = max_mm;
  t.arm = a;
  return t;
}

}  // namespace

TEST_CASE("the total of several runs keeps the frame rate and the arm's bias, in the table and in its JSON") {
  const std::vector<RunTable> runs = {run("can", 12.0, 3, 0.2, -0.1, 0.4), run("gear", 10.0, 1, 0.6, 0.5, 0.9)};
  const RunTable total = sum_tables(runs);
  CHECK(total.label == "total");
  CHECK(total.frame_rate_hz == 12.0);
  CHECK(total.counters.parts == 6);
  REQUIRE(total.arm.has_value());
  CHECK(total.arm->strikes == 4);
  // (3 x -0.1 + 1 x 0.5) / 4 and (3 x 0.2 + 1 x 0.6) / 4, computed here by hand.
  CHECK(total.arm->error_bias_mm == doctest::Approx(0.05));
  CHECK(total.arm->error_mean_mm == doctest::Approx(0.3));
  CHECK(total.arm->error_max_mm == 0.9);
  const nlohmann::json j = to_json(total);
  CHECK(j.at("frame_rate_hz").get<double>() == 12.0);
  CHECK(j.at("reject_error_bias_mm").get<double>() == doctest::Approx(0.05));
  CHECK(j.at("reject_error_mean_mm").get<double>() == doctest::Approx(0.3));
  CHECK(j.at("belt_speed_mm_s").get<double>() == 400.0);
}

TEST_CASE("a run whose arm scored no strike does not pull the total's errors towards 0") {
  const RunTable total = sum_tables({run("can", 12.0, 2, 0.4, 0.3, 0.5), run("gear", 12.0, 0, 0.0, 0.0, 0.0)});
  REQUIRE(total.arm.has_value());
  CHECK(total.arm->error_bias_mm == doctest::Approx(0.3));
  CHECK(total.arm->error_mean_mm == doctest::Approx(0.4));
}
