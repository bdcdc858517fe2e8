#include <doctest/doctest.h>
#include "cell/vision/verify.hpp"
