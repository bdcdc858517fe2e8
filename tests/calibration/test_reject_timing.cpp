#include <doctest/doctest.h>

#include <random>

#include "calibration/reject_timing.hpp"

TEST_CASE("reject_latency_and_arm_position_from_confirmed_test_fires") {
  std::mt19937 rng(11);
  std::normal_distribution<double> jitter_ms(0.0, 0.8);
  std::vector<calibration::TestFire> fires;
  for (int i = 0; i < 30; ++i) {
    calibration::TestFire f;
    f.fire_s = 1.0 + i * 0.5;
    if (i % 10 != 3) {
      f.confirm_s = f.fire_s + (12.0 + jitter_ms(rng)) / 1000.0;
      f.part_x_mm = 412.0 + jitter_ms(rng);
    }
    fires.push_back(f);
  }
  const auto res = calibration::fit_reject_arm(fires, std::nullopt);
  REQUIRE_MESSAGE(res.error.empty(), res.error);
  CHECK(res.arm.latency_ms == doctest::Approx(12.0).epsilon(0.03));
  CHECK(res.arm.jitter_ms == doctest::Approx(0.8).epsilon(0.35));
  CHECK(res.arm.arm_x_mm == doctest::Approx(412.0).epsilon(0.002));
  CHECK(res.arm.fires == 30);
  CHECK(res.arm.missed == 3);
}

TEST_CASE("reject_fit_uses_the_entered_arm_x_or_refuses") {
  std::vector<calibration::TestFire> fires{{0.0, 0.010, {}}, {1.0, 1.011, {}}, {2.0, 2.012, {}}};
  const auto entered = calibration::fit_reject_arm(fires, 300.0);
  REQUIRE(entered.arm.present);
  CHECK(entered.arm.latency_ms == doctest::Approx(11.0));
  CHECK(entered.arm.arm_x_mm == 300.0);
  CHECK_FALSE(calibration::fit_reject_arm(fires, std::nullopt).arm.present);
  CHECK(calibration::fit_reject_arm({{0.0, {}, {}}}, 1.0).error.find("at least 3 confirmed") !=
        std::string::npos);
  CHECK(calibration::fit_reject_arm({{1.0, 0.5, {}}}, 1.0).error.find("after their fires") !=
        std::string::npos);
}
