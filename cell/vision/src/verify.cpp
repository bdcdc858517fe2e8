// verify: see verify.hpp
#include "cell/vision/verify.hpp"
