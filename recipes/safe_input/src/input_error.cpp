#include "safe_input/input_error.hpp"

#include <sstream>

namespace safe_input {

std::string InputError::message() const {
  // ostringstream rather than string += : GCC 12 warns falsely (-Wrestrict) on the latter.
  std::ostringstream m;
  m << file.string();
  if (line > 0) m << ':' << line;
  m << ": ";
  if (!key.empty()) m << key << ": ";
  m << "expected " << expected;
  if (!got.empty()) m << ", got " << got;
  return m.str();
}

}  // namespace safe_input
