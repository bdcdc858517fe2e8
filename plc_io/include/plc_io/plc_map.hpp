#pragma once
// The PLC's register map (docs/modbus-register-map.md is its table) and the handshake behind it.
// Pure: the cell publishes a CellSnapshot, the map turns it into one register image; the PLC's
// writes are decoded into PlcCommands with an acknowledge bit per control bit. Time comes in.
#include <array>
#include <cstdint>
#include <optional>
#include <span>

#include "plc_io/clock.hpp"
#include "plc_io/modbus_frame.hpp"
#include "plc_io/register_words.hpp"

namespace plc_io {

// ---- Addresses (0-based; the 3xxxx/4xxxx form is 30001/40001 + address) ----
namespace reg {
// Input registers (function 04), cell -> PLC; mirrored in holding registers at `mirror_base`.
constexpr std::uint16_t map_version = 0;
constexpr std::uint16_t test_u16 = 1;         // always 0x1234
constexpr std::uint16_t test_u32 = 2;         // 2 regs, always 0x12345678 in the configured order
constexpr std::uint16_t test_f32 = 4;         // 2 regs, always 1234.5f
constexpr std::uint16_t status = 6;           // StatusBit
constexpr std::uint16_t ack = 7;              // ControlBit positions, each mirrors its request
constexpr std::uint16_t fault_code = 8;
constexpr std::uint16_t active_recipe = 9;
constexpr std::uint16_t heartbeat = 10;       // +1 per publish (the cell's loop is alive)
constexpr std::uint16_t results_pending = 11; // results in the FIFO, 0..8
constexpr std::uint16_t inspection_sequence = 12;  // u32, latest published result
constexpr std::uint16_t result_sequence = 14;      // u32, the result shown (oldest unacknowledged)
constexpr std::uint16_t result_verdict = 16;       // Verdict
constexpr std::uint16_t result_reason = 17;        // RejectReason
constexpr std::uint16_t result_score = 18;         // f32
constexpr std::uint16_t result_x_mm = 20;          // f32
constexpr std::uint16_t result_y_mm = 22;          // f32
constexpr std::uint16_t result_angle_deg = 24;     // f32
constexpr std::uint16_t result_processing_us = 26; // u32
constexpr std::uint16_t result_belt_0p1mm = 28;    // u32, belt travel at capture in 0.1 mm, wraps
constexpr std::uint16_t count_total = 30;          // counters: u32 each
constexpr std::uint16_t count_accepts = 32;
constexpr std::uint16_t count_rejects = 34;        // all rejects, not_inspected included
constexpr std::uint16_t count_no_match = 36;
constexpr std::uint16_t count_low_score = 38;
constexpr std::uint16_t count_defect = 40;
constexpr std::uint16_t count_size = 42;
constexpr std::uint16_t count_not_inspected = 44;
constexpr std::uint16_t count_rejects_fired = 46;
constexpr std::uint16_t count_rejects_confirmed = 48;
constexpr std::uint16_t count_confirm_faults = 50;
constexpr std::uint16_t count_results_overrun = 52;
constexpr std::uint16_t belt_speed_mm_s = 54;      // f32, the speed the cell uses
constexpr std::uint16_t fault_bits = 56;           // bit n-1 set while fault code n is active
constexpr std::uint16_t fault_code_count_reg = 57; // how many fault codes (and counters) there are
constexpr std::uint16_t count_faults = 58;         // u32 per fault code n at 58 + 2 (n - 1)
constexpr std::uint16_t count_reject_inhibit_changes = 78;  // u32, since start (not reset)
constexpr std::uint16_t count_writes_refused = 80;  // u32: PLC writes refused by the map, since start
constexpr std::uint16_t head_state = 82;           // HeadStateCode
constexpr std::uint16_t head_pan_deg = 83;         // f32, the head's pose read back
constexpr std::uint16_t head_tilt_deg = 85;        // f32
constexpr std::uint16_t head_followed_sequence = 87;  // u32, the followed part's result sequence; 0: none
constexpr std::uint16_t input_count = 89;          // one read of 0..88 is one snapshot

// Holding registers (functions 03/06/16), PLC -> cell.
constexpr std::uint16_t control = 0;               // ControlBit
constexpr std::uint16_t requested_recipe = 1;
constexpr std::uint16_t plc_heartbeat = 2;         // the PLC changes it; watchdog
constexpr std::uint16_t plc_belt_speed_mm_s = 3;   // f32, used when no encoder: both in one function 16
constexpr std::uint16_t holding_count = 5;
constexpr std::uint16_t mirror_base = 100;         // holding 100..188 = input 0..88, read-only

constexpr std::uint16_t map_version_value = 3;
constexpr std::uint16_t test_u16_value = 0x1234;
constexpr std::uint32_t test_u32_value = 0x12345678;
constexpr float test_f32_value = 1234.5f;
}  // namespace reg

enum class StatusBit : std::uint16_t {
  ready = 0, online = 1, busy = 2, result_valid = 3, last_part_passed = 4, fault = 5,
  recipe_change_done = 6, recipe_change_failed = 7, reject_armed = 8, reject_confirm_fault = 9,
  results_overrun = 10, plc_watchdog_expired = 11, reject_inhibited = 12, safe_state = 13,
};

enum class ControlBit : std::uint16_t {
  online_request = 0, result_ack = 1, reset_counters = 2, clear_fault = 3,
  execute_recipe_change = 4, reject_inhibit = 5,
};

constexpr std::uint16_t bit(StatusBit b) { return static_cast<std::uint16_t>(1u << static_cast<unsigned>(b)); }
constexpr std::uint16_t bit(ControlBit b) { return static_cast<std::uint16_t>(1u << static_cast<unsigned>(b)); }

enum class Verdict : std::uint16_t { none = 0, accept = 1, reject = 2 };
enum class RejectReason : std::uint16_t {
  none = 0, no_match = 1, low_score = 2, defect = 3, size = 4, not_inspected = 5, missing_hole = 6,
};

// Register 8 and the fault block (docs/modbus-register-map.md, "Fault codes").
enum class FaultCode : std::uint16_t {
  none = 0,
  plc_watchdog = 1,     // the PLC's heartbeat stopped (the map sees this itself)
  reject_confirm = 2,   // a reject pulse was not confirmed in its window
  reject_output = 3,    // the reject output refused a pulse
  camera = 4,           // no frames, or frames that cannot be inspected
  frames_dropped = 5,   // frames dropped between acquisition and processing
  belt = 6,             // the belt position could not be read, or its travel is not finite
  reject_too_late = 7,  // a reject whose strike point had passed
  record = 8,           // a verdict or counter could not be recorded
  head = 9,             // the pan/tilt head did not reach or report its pose
  part_lost = 10,       // a track long enough to be a part was dropped without a verdict
};
constexpr std::size_t fault_code_count = 10;

// Every fault the cell publishes: whether it is active now and how often it has occurred (the
// cell's own count: frames for frames_dropped, pulses for reject_confirm, episodes elsewhere).
// register 8 shows the first active one in priority order (fault_priority).
struct FaultTable {
  std::array<bool, fault_code_count> active{};
  std::array<std::uint32_t, fault_code_count> count{};

  void set(FaultCode code, bool is_active, std::uint32_t occurrences);
  void set_active(FaultCode code, bool is_active);
  bool is_active(FaultCode code) const;
  std::uint32_t occurrences(FaultCode code) const;
  bool any() const;
  FaultCode first_active() const;  // FaultCode::none when none is
  std::uint16_t bits() const;      // bit n-1 for code n
};

// The order register 8 reports active faults in: what stops inspection first, then what loses
// rejects, then the rest.
inline constexpr std::array<FaultCode, fault_code_count> fault_priority = {
    FaultCode::plc_watchdog, FaultCode::camera, FaultCode::belt, FaultCode::frames_dropped,
    FaultCode::record, FaultCode::reject_confirm, FaultCode::reject_output,
    FaultCode::reject_too_late, FaultCode::part_lost, FaultCode::head,
};

// Register 82: the pan/tilt head's state (none when the cell has no head).
enum class HeadStateCode : std::uint16_t { none = 0, idle = 1, following = 2, returning = 3, fault = 4 };

struct HeadPublished {
  HeadStateCode state = HeadStateCode::none;
  float pan_deg = 0.0f, tilt_deg = 0.0f;
  std::uint32_t followed_sequence = 0;  // 0: none
};

struct InspectionResult {
  std::uint32_t sequence = 0;
  Verdict verdict = Verdict::none;
  RejectReason reason = RejectReason::none;
  float score = 0.0f;
  float x_mm = 0.0f;
  float y_mm = 0.0f;
  float angle_deg = 0.0f;
  std::uint32_t processing_time_us = 0;
  double belt_at_capture_mm = 0.0;
};

struct CellCounters {
  std::uint32_t total = 0, accepts = 0, rejects = 0;
  std::uint32_t no_match = 0, low_score = 0, defect = 0, size = 0, not_inspected = 0;
  std::uint32_t rejects_fired = 0, rejects_confirmed = 0, confirm_faults = 0;
};

// What the cell publishes, as one plain value (copied under a lock, never half-updated).
// Fault bit, fault code and fault block follow from `faults` (the map adds the PLC watchdog).
struct CellSnapshot {
  bool ready = false, online = false, busy = false;
  bool reject_armed = false;
  bool safe_state = false;  // every part is being rejected as not inspected
  FaultTable faults;
  std::uint16_t active_recipe = 0;
  std::uint32_t sequence = 0;  // of the latest result
  CellCounters counters;
  float belt_speed_mm_s = 0.0f;
  HeadPublished head;
};

// What the PLC asked for since the last take_commands().
struct PlcCommands {
  bool online_request = false;   // level
  bool reject_inhibit = false;   // level
  bool reset_counters = false;   // request seen (rising edge); acknowledged at the next publish
  bool clear_fault = false;      // likewise
  std::optional<std::uint16_t> recipe_change;  // requested number; answer with report_recipe_change
  std::uint16_t requested_recipe = 0;
  std::uint16_t plc_heartbeat = 0;
  bool watchdog_expired = false;  // the PLC's heartbeat stopped for the configured time
  std::optional<float> belt_speed_mm_s;  // set once the PLC has written a valid one
};

struct PlcMapConfig {
  WordOrder word_order = WordOrder::high_first;
  TimeNs plc_watchdog_ns = 0;  // 0: watchdog off
  std::uint8_t unit_id = 1;
  float max_belt_speed_mm_s = 10000.0f;  // a PLC belt speed must be finite, in (0, this]
};

constexpr std::size_t result_fifo_depth = 8;

class PlcMap {
 public:
  explicit PlcMap(PlcMapConfig config, TimeNs now = 0);

  // The cell's side. New results enter the FIFO in order; when it is full they are dropped and
  // the overrun bit latches (until clear_fault) — the PLC keeps the ones it has not seen yet.
  void publish(const CellSnapshot& snapshot, std::span<const InspectionResult> new_results, TimeNs now);
  PlcCommands take_commands(TimeNs now);
  void report_recipe_change(bool ok);  // visible, with its ack bit, at the next publish

  // The PLC's side: a request already checked by modbus::check_frame against policy(). A write
  // is checked whole, then every value applied, then the control logic runs once: one request is
  // one change. A write the map refuses changes nothing and is answered with an exception.
  std::size_t execute(const modbus::Request& request, TimeNs now,
                      std::span<std::uint8_t, modbus::max_adu_bytes> reply);
  modbus::RequestPolicy policy(bool writes_allowed) const;
  bool reject_inhibit_requested() const;  // control bit 5 as last written

  std::span<const std::uint16_t, reg::input_count> input_image() const { return image_; }
  std::span<const std::uint16_t, reg::holding_count> holding() const { return holding_; }

 private:
  std::optional<modbus::Exception> refuse_write(const modbus::Request& request) const;
  void apply_write(const modbus::Request& request, TimeNs now);
  void on_control(std::uint16_t old_bits, std::uint16_t new_bits);
  void track_watchdog(TimeNs now);
  void refresh(TimeNs now);
  bool watchdog_expired(TimeNs now) const;

  PlcMapConfig config_;
  CellSnapshot snapshot_;
  std::array<InspectionResult, result_fifo_depth> fifo_{};
  std::size_t fifo_head_ = 0, fifo_size_ = 0;
  InspectionResult last_result_{};  // shown when the FIFO is empty (result_valid = 0)
  bool overrun_ = false;
  std::uint32_t overrun_count_ = 0;
  std::uint16_t heartbeat_ = 0;
  std::array<std::uint16_t, reg::holding_count> holding_{};
  std::array<std::uint16_t, reg::input_count> image_{};
  // Handshake: acks visible now, acks that become visible at the next publish, edges to deliver.
  std::uint16_t ack_ = 0, ack_at_publish_ = 0, levels_taken_ = 0;
  bool reset_pending_ = false, clear_pending_ = false;
  std::optional<std::uint16_t> recipe_pending_;
  bool recipe_in_progress_ = false;
  std::optional<bool> recipe_outcome_;   // reported, waiting for publish
  bool recipe_done_ = false, recipe_failed_ = false;
  bool belt_speed_written_ = false;
  TimeNs heartbeat_changed_at_ = 0;
  bool watchdog_was_expired_ = false;
  std::uint32_t watchdog_expiries_ = 0;
  std::uint32_t inhibit_changes_ = 0, writes_refused_ = 0;
};

}  // namespace plc_io
