#pragma once
// The sidecar of recorded footage: one JSON object per line, per frame, in frame order:
//
//   {"index":0,"sequence":17,"exposure_ns":1250000000,"belt_travel_mm":50.0}
//
// index: the frame's place in the file, 0, 1, 2, ...; sequence: the camera's frame counter (gaps
// are frames the camera made that the recording does not hold); exposure_ns: mid-exposure time on
// the recording cell's clock; belt_travel_mm: belt travel at that instant, or absent when the
// recording had no belt (then every line lacks it). Times strictly increase; numbers are written
// so that they read back bit for bit.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "plc_io/clock.hpp"

namespace cell::camera {

struct SidecarRecord {
  std::uint64_t index = 0;
  std::uint64_t sequence = 0;
  plc_io::TimeNs exposure_ns = 0;
  std::optional<double> belt_travel_mm;
};

// One line, without the newline.
std::string format_sidecar_line(const SidecarRecord& record);

// Reads and checks a whole sidecar. Throws std::invalid_argument naming the file, the line and the
// key ("run/frames.jsonl:3: exposure_ns: expected more than the previous line's 1000, got 900").
std::vector<SidecarRecord> read_sidecar(const std::string& path);

}  // namespace cell::camera
