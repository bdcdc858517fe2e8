#pragma once
// The cell's faults as the PLC's fault table numbers them (plc_io::FaultCode;
// docs/modbus-register-map.md, "Fault codes"): built in one place from the loop, the records and
// the pan/tilt head, published to the PLC (register 8, the fault block) and shown by the HMI's
// banner and /metrics, which take their names and texts from the one table below.
#include <cstdint>
#include <span>

#include "cell/line/cell_loop.hpp"
#include "cell/line/head_follow.hpp"
#include "plc_io/plc_map.hpp"

namespace cell::services {

// What the loop does not know itself: the records' failed batches and the head.
struct FaultSources {
  bool records_fault = false;
  std::uint32_t records_faults = 0;  // batches not committed
  line::HeadSnapshot head;
};

// Every fault the cell publishes but the PLC's watchdog (the map sees that one itself), with its
// occurrences from `total` (the counters as the PLC sees them).
plc_io::FaultTable cell_faults(const line::LoopFaults& loop, const line::Counters& total, const FaultSources& more);

// The head as input registers 82-88 show it.
plc_io::HeadPublished head_published(const line::HeadSnapshot& h);
const char* to_string(plc_io::HeadStateCode state);  // none, idle, following, returning, fault

// What each fault code means to the people at the line.
struct FaultText {
  plc_io::FaultCode code;
  const char* name;  // stable (the enum's name): /metrics' label, the banner's data-fault
  const char* title;
  const char* what_to_do;
};
// Every code of the fault table, 1 to plc_io::fault_code_count, in code order.
std::span<const FaultText> fault_texts();
const FaultText& fault_text(plc_io::FaultCode code);  // code must not be none

}  // namespace cell::services
