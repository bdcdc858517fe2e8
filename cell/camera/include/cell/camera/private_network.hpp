#pragma once
// The private network namespace every use of Aravis in tests and benchmarks runs in: GigE Vision
// discovery broadcasts on every interface, so only loopback may be visible.
#include <string>

namespace cell::camera {

// Moves this process into a new network namespace with only `lo`, up (unshare(CLONE_NEWNET)),
// once per process. A namespace belongs to a thread, so this must run while the process has one
// thread (before Aravis or anything else starts one); it refuses otherwise. Returns empty on
// success, else why not (no privilege: needs root or CAP_SYS_ADMIN).
std::string enter_private_network();

// Empty when `lo` is the only interface this process sees; else the interfaces it sees.
std::string check_loopback_only();

}  // namespace cell::camera
