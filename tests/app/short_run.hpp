#pragma once
// A short simulated run for the app tests: one product at 400 mm/s (10 Hz frames, a few
// seconds of belt), half the parts defective so there are rejects to fire, the shipped recipes.
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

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

// A loopback port free at the time of asking (the server binds it right after).
inline int free_port() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  bind(fd, reinterpret_cast<sockaddr*>(&sa), sizeof sa);
  socklen_t len = sizeof sa;
  getsockname(fd, reinterpret_cast<sockaddr*>(&sa), &len);
  close(fd);
  return ntohs(sa.sin_port);
}
