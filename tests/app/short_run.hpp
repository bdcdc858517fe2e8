#pragma once
// A short simulated run for the field-I/O tests: one product at 400 mm/s (10 Hz frames, a few
// seconds of belt), half the parts defective so there are rejects to fire, the shipped recipes.
#include <cstdint>
#include <string>

#include "cell/app/sim_run.hpp"

inline cell::app::SimRunOptions short_run(const std::string& product, int parts, std::uint64_t seed,
                                          double defect_rate = 0.5) {
  cell::app::SimRunOptions o;
  o.product = product;
  o.parts = parts;
  o.speed_mm_s = 400.0;
  o.defect_rate = defect_rate;
  o.seed = seed;
  o.recipes_dir = CELL_SOURCE_DIR "/recipes/products";
  return o;
}
