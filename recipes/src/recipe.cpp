#include "recipes/recipe.hpp"

namespace recipes {

const char* to_string(MatchMethod m) {
  switch (m) {
    case MatchMethod::l1: return "l1";
    case MatchMethod::l2: return "l2";
    case MatchMethod::ncc: return "ncc";
  }
  return "unknown";
}

}  // namespace recipes
