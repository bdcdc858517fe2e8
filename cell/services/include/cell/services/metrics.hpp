#pragma once
// /metrics: the cell in Prometheus's text exposition format (version 0.0.4): the counters, the
// rates a dashboard wants at a glance, the inspection-time and reject-lateness histograms, the
// active faults, and the state of the camera, the PLC link and the MQTT publisher.
#include <cstdint>
#include <optional>
#include <string>

#include "cell/services/live_feed.hpp"

namespace cell::services {

struct PublisherState {
  bool connected = false;
  std::uint64_t queued = 0;     // verdicts and counters waiting for the broker's acknowledgement
  std::uint64_t published = 0;  // acknowledged since start
};

// The exposition of one status (an empty cell before the first status is published).
std::string prometheus_text(const LiveStatus* status, const std::optional<PublisherState>& mqtt);

}  // namespace cell::services
