#pragma once
// Every Aravis test runs in a private network namespace with only loopback up. The first use moves
// the test process into one (before any thread starts: doctest runs test cases on the main
// thread, and this comes first in each); without the privilege the test case says SKIPPED and
// runs no Aravis at all.
#include <string>

#include <doctest/doctest.h>

#include "cell/camera/private_network.hpp"

#define SKIP_WITHOUT_PRIVATE_NETWORK()                                                   \
  do {                                                                                   \
    const std::string why_not = cell::camera::enter_private_network();                   \
    if (!why_not.empty()) {                                                              \
      MESSAGE("SKIPPED: cannot run Aravis in a private network namespace: " << why_not); \
      return;                                                                            \
    }                                                                                    \
  } while (false)
