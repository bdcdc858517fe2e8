#include "cell/services/cell_faults.hpp"

#include <algorithm>
#include <cassert>

namespace cell::services {
namespace {

using plc_io::FaultCode;

std::uint32_t u32(std::uint64_t v) { return static_cast<std::uint32_t>(v); }

constexpr FaultText kFaultTexts[] = {
    {FaultCode::plc_watchdog, "plc_watchdog", "PLC heartbeat stopped",
     "The PLC stopped incrementing its heartbeat: nobody hears the verdicts, so every part is rejected. Check the "
     "PLC program and its network link; the fault clears when the heartbeat resumes."},
    {FaultCode::reject_confirm, "reject_confirm", "Reject not confirmed",
     "A reject pulse was not seen by the sensor at the arm within its window. Check the arm, its air and its sensor "
     "(jam, bin full), then clear the fault from the PLC (control bit 3)."},
    {FaultCode::reject_output, "reject_output", "Reject output refused a pulse",
     "The reject output (GPIO or remote I/O) refused a pulse: check its link and wiring, then clear the fault from "
     "the PLC (control bit 3)."},
    {FaultCode::camera, "camera", "Camera silent",
     "No complete frames are coming: check the camera's power, cable and trigger. Every part that was in view is "
     "rejected as not_inspected; the fault clears once frames flow again and the belt has moved a view's length."},
    {FaultCode::frames_dropped, "frames_dropped", "Frames lost or late",
     "Frames went missing where a part could have crossed unseen, or were processed too long after their exposure; "
     "every part is rejected for a while. Check the camera link for packet loss, lower the belt speed or frame rate, "
     "or relieve the CPU. It clears by itself."},
    {FaultCode::belt, "belt", "Belt position unreadable",
     "The belt's position could not be read (encoder or its link): frames cannot be placed, so they are not "
     "inspected. Check the encoder and its cable; it clears with the next good reading."},
    {FaultCode::reject_too_late, "reject_too_late", "Reject too late",
     "A verdict or a pulse came after its part had passed the arm; every part is rejected for a while. Slow the belt "
     "or move the arm downstream. It clears by itself."},
    {FaultCode::record, "record", "Records not written",
     "A verdict could not be recorded (disk full, database fault); the cell is in its safe state. Free the disk or "
     "check the database (`cell events`), then clear the fault from the PLC."},
    {FaultCode::head, "head", "Pan/tilt head not answering",
     "The pan/tilt head did not reach or report its pose. The cell keeps inspecting with its fixed camera; check the "
     "head's power and link. It clears by itself when the head answers again."},
    {FaultCode::part_lost, "part_lost", "Part seen too rarely",
     "A part crossed the zone seen too few times to judge (rejected as not inspected); every part is rejected for a "
     "while. Check the frame rate against the belt speed, and the lighting. It clears by itself."},
};

// The table covers every code of the map, each at its code's place.
constexpr bool in_code_order() {
  std::size_t i = 0;
  for (const FaultText& t : kFaultTexts)
    if (static_cast<std::size_t>(t.code) != ++i) return false;
  return i == plc_io::fault_code_count;
}
static_assert(in_code_order(), "kFaultTexts: one entry per plc_io::FaultCode, in code order");

}  // namespace

std::span<const FaultText> fault_texts() { return kFaultTexts; }

const FaultText& fault_text(FaultCode code) {
  assert(code != FaultCode::none);
  return kFaultTexts[static_cast<std::size_t>(code) - 1];
}

plc_io::FaultTable cell_faults(const line::LoopFaults& f, const line::Counters& total, const FaultSources& more) {
  plc_io::FaultTable t;
  // The inputs: no frames (or only incomplete ones), no belt position. Code 4 counts fault episodes
  // and incomplete frames dropped; code 6 counts failed belt reads.
  t.set(FaultCode::camera, f.camera, u32(total.camera_faults + total.frames_corrupt));
  t.set(FaultCode::belt, f.belt, u32(total.belt_faults));
  t.set(FaultCode::reject_confirm, f.reject_confirm, u32(total.rejects_unconfirmed));
  t.set(FaultCode::reject_output, f.reject_output, u32(total.reject_output_faults));
  // The timing faults: frames the loop did not see in time (lost, or processed late), and rejects
  // after their strike point (a late verdict, or a pulse late by more than the strike tolerance).
  t.set(FaultCode::frames_dropped, f.frames_lost || f.loop_behind, u32(total.frames_dropped + total.frames_late));
  t.set(FaultCode::reject_too_late, f.reject_late, u32(total.rejects_too_late + total.pulses_late));
  // A part that crossed seen too few times to judge (rejected as not inspected), and a verdict the
  // records could not take: both hold the safe state.
  t.set(FaultCode::part_lost, f.part_lost, u32(total.parts_lost));
  // The records' own fault (a batch not committed) and the loop's latch of it are one fault.
  t.set(FaultCode::record, f.record || more.records_fault, std::max(u32(total.record_faults), more.records_faults));
  t.set(FaultCode::head, more.head.fault, u32(more.head.faults));
  return t;
}

plc_io::HeadPublished head_published(const line::HeadSnapshot& h) {
  using plc_io::HeadStateCode;
  plc_io::HeadPublished p;
  if (!h.present) return p;
  switch (h.state) {
    case tracking::HeadState::idle: p.state = HeadStateCode::idle; break;
    case tracking::HeadState::following: p.state = HeadStateCode::following; break;
    case tracking::HeadState::returning: p.state = HeadStateCode::returning; break;
    case tracking::HeadState::fault: p.state = HeadStateCode::fault; break;
  }
  if (h.fault) p.state = HeadStateCode::fault;
  p.pan_deg = static_cast<float>(h.pose.pan_deg);
  p.tilt_deg = static_cast<float>(h.pose.tilt_deg);
  p.followed_sequence = h.followed_seq ? u32(*h.followed_seq) : 0;
  return p;
}

const char* to_string(plc_io::HeadStateCode state) {
  switch (state) {
    case plc_io::HeadStateCode::none: return "none";
    case plc_io::HeadStateCode::idle: return "idle";
    case plc_io::HeadStateCode::following: return "following";
    case plc_io::HeadStateCode::returning: return "returning";
    case plc_io::HeadStateCode::fault: return "fault";
  }
  return "none";
}

}  // namespace cell::services
