#pragma once
// A minimal recipe for a simulated product, taught from one rendered good part. Used until a
// recipe library is given (cell run --recipes DIR).
#include "cell/sim/render.hpp"
#include "recipes/recipe.hpp"

namespace cell::app {

recipes::Recipe minimal_sim_recipe(sim::Product product, double px_per_mm);

}  // namespace cell::app
