#include "plc_io/plc_map.hpp"

#include <algorithm>
#include <cmath>

namespace plc_io {
namespace {

constexpr std::uint16_t level_bits = bit(ControlBit::online_request) | bit(ControlBit::reject_inhibit);

template <std::size_t N>
std::span<std::uint16_t, 2> pair_at(std::array<std::uint16_t, N>& regs, std::uint16_t address) {
  return std::span<std::uint16_t, 2>(regs.data() + address, 2);
}

std::uint32_t belt_0p1mm(double mm) {
  // Wraps modulo 2^32 (about 430 km of belt): the PLC uses differences.
  const double tenths = std::floor(mm * 10.0);
  const double wrapped = std::fmod(tenths, 4294967296.0);
  return static_cast<std::uint32_t>(wrapped < 0 ? wrapped + 4294967296.0 : wrapped);
}

std::size_t index_of(FaultCode code) { return static_cast<std::size_t>(code) - 1; }

bool valid_code(FaultCode code) {
  return code != FaultCode::none && static_cast<std::size_t>(code) <= fault_code_count;
}

}  // namespace

void FaultTable::set(FaultCode code, bool is_active, std::uint32_t occurrences) {
  if (!valid_code(code)) return;
  active[index_of(code)] = is_active;
  count[index_of(code)] = occurrences;
}

void FaultTable::set_active(FaultCode code, bool is_active) {
  if (valid_code(code)) active[index_of(code)] = is_active;
}

bool FaultTable::is_active(FaultCode code) const { return valid_code(code) && active[index_of(code)]; }

std::uint32_t FaultTable::occurrences(FaultCode code) const {
  return valid_code(code) ? count[index_of(code)] : 0;
}

bool FaultTable::any() const { return std::find(active.begin(), active.end(), true) != active.end(); }

FaultCode FaultTable::first_active() const {
  for (FaultCode c : fault_priority)
    if (is_active(c)) return c;
  return FaultCode::none;
}

std::uint16_t FaultTable::bits() const {
  std::uint16_t b = 0;
  for (std::size_t i = 0; i < fault_code_count; ++i)
    if (active[i]) b = static_cast<std::uint16_t>(b | (1u << i));
  return b;
}

PlcMap::PlcMap(PlcMapConfig config, TimeNs now) : config_(config), heartbeat_changed_at_(now) {
  refresh(now);
}

void PlcMap::publish(const CellSnapshot& snapshot, std::span<const InspectionResult> new_results,
                     TimeNs now) {
  snapshot_ = snapshot;
  for (const auto& r : new_results) {
    if (fifo_size_ == result_fifo_depth) {
      overrun_ = true;
      ++overrun_count_;
      continue;
    }
    fifo_[(fifo_head_ + fifo_size_) % result_fifo_depth] = r;
    ++fifo_size_;
  }
  if (!new_results.empty()) last_result_ = new_results.back();
  const std::uint16_t control = holding_[reg::control];
  // Acks for what the cell has taken become visible together with the state that results from it.
  if (ack_at_publish_ & bit(ControlBit::reset_counters)) overrun_count_ = 0;
  if (ack_at_publish_ & bit(ControlBit::clear_fault)) overrun_ = false;
  ack_ |= static_cast<std::uint16_t>(ack_at_publish_ & control & ~level_bits);
  ack_ = static_cast<std::uint16_t>((ack_ & ~level_bits) | (levels_taken_ & level_bits));
  ack_at_publish_ = 0;
  if (recipe_outcome_) {
    recipe_done_ = *recipe_outcome_;
    recipe_failed_ = !*recipe_outcome_;
    recipe_in_progress_ = false;
    recipe_outcome_.reset();
    if (control & bit(ControlBit::execute_recipe_change)) ack_ |= bit(ControlBit::execute_recipe_change);
  }
  ++heartbeat_;
  refresh(now);
}

PlcCommands PlcMap::take_commands(TimeNs now) {
  PlcCommands c;
  const std::uint16_t control = holding_[reg::control];
  c.online_request = control & bit(ControlBit::online_request);
  c.reject_inhibit = control & bit(ControlBit::reject_inhibit);
  levels_taken_ = control & level_bits;
  c.reset_counters = reset_pending_;
  c.clear_fault = clear_pending_;
  if (reset_pending_) ack_at_publish_ |= bit(ControlBit::reset_counters);
  if (clear_pending_) ack_at_publish_ |= bit(ControlBit::clear_fault);
  reset_pending_ = clear_pending_ = false;
  if (recipe_pending_) {
    c.recipe_change = recipe_pending_;
    recipe_pending_.reset();
    recipe_in_progress_ = true;
  }
  c.requested_recipe = holding_[reg::requested_recipe];
  c.plc_heartbeat = holding_[reg::plc_heartbeat];
  c.watchdog_expired = watchdog_expired(now);
  if (belt_speed_written_) {
    std::array<std::uint16_t, 2> w{holding_[reg::plc_belt_speed_mm_s], holding_[reg::plc_belt_speed_mm_s + 1]};
    c.belt_speed_mm_s = get_f32(w, config_.word_order);
  }
  return c;
}

void PlcMap::report_recipe_change(bool ok) {
  if (recipe_in_progress_) recipe_outcome_ = ok;  // an answer to nothing asked is ignored
}

bool PlcMap::watchdog_expired(TimeNs now) const {
  return config_.plc_watchdog_ns > 0 && now - heartbeat_changed_at_ > config_.plc_watchdog_ns;
}

void PlcMap::on_control(std::uint16_t old_bits, std::uint16_t new_bits) {
  const auto rising = static_cast<std::uint16_t>(new_bits & ~old_bits);
  const auto falling = static_cast<std::uint16_t>(old_bits & ~new_bits);
  ack_ = static_cast<std::uint16_t>(ack_ & ~(falling & ~level_bits));
  ack_at_publish_ = static_cast<std::uint16_t>(ack_at_publish_ & ~falling);
  if ((rising | falling) & bit(ControlBit::reject_inhibit)) ++inhibit_changes_;
  if (rising & bit(ControlBit::result_ack)) {
    if (fifo_size_ > 0) {
      fifo_head_ = (fifo_head_ + 1) % result_fifo_depth;
      --fifo_size_;
    }
    ack_ |= bit(ControlBit::result_ack);
  }
  if (rising & bit(ControlBit::reset_counters)) reset_pending_ = true;
  if (rising & bit(ControlBit::clear_fault)) clear_pending_ = true;
  if (rising & bit(ControlBit::execute_recipe_change)) {
    recipe_pending_ = holding_[reg::requested_recipe];
    recipe_done_ = recipe_failed_ = false;
  }
}

bool PlcMap::reject_inhibit_requested() const {
  return (holding_[reg::control] & bit(ControlBit::reject_inhibit)) != 0;
}

// The belt speed is one f32 in two registers: only a function 16 that writes both at once can
// set it (two function 06 writes would leave a torn value in between), and only a finite speed
// in (0, max] (a NaN or negative speed would poison the travel for good).
std::optional<modbus::Exception> PlcMap::refuse_write(const modbus::Request& request) const {
  constexpr std::uint16_t first = reg::plc_belt_speed_mm_s, second = reg::plc_belt_speed_mm_s + 1;
  const std::uint32_t a = request.address, end = a + request.quantity;  // [a, end)
  const bool touches = a <= second && end > first;
  if (!touches) return std::nullopt;
  const bool both = a <= first && end > second;
  if (request.function != modbus::Function::write_multiple_registers || !both)
    return modbus::Exception::illegal_data_address;
  const std::array<std::uint16_t, 2> w{request.values[first - a], request.values[second - a]};
  const float v = get_f32(w, config_.word_order);
  if (!std::isfinite(v) || !(v > 0.0f) || v > config_.max_belt_speed_mm_s)
    return modbus::Exception::illegal_data_value;
  return std::nullopt;
}

void PlcMap::apply_write(const modbus::Request& request, TimeNs now) {
  const auto before = holding_;
  for (std::uint16_t i = 0; i < request.quantity; ++i)
    holding_[static_cast<std::size_t>(request.address + i)] = request.values[i];
  const auto written = [&](std::uint16_t address) {
    return address >= request.address && address < request.address + request.quantity;
  };
  if (written(reg::plc_heartbeat) && holding_[reg::plc_heartbeat] != before[reg::plc_heartbeat])
    heartbeat_changed_at_ = now;
  if (written(reg::plc_belt_speed_mm_s)) belt_speed_written_ = true;  // both, by refuse_write()
  if (written(reg::control)) on_control(before[reg::control], holding_[reg::control]);
}

void PlcMap::track_watchdog(TimeNs now) {
  const bool expired = watchdog_expired(now);
  if (expired && !watchdog_was_expired_) ++watchdog_expiries_;
  watchdog_was_expired_ = expired;
}

void PlcMap::refresh(TimeNs now) {
  track_watchdog(now);
  const auto order = config_.word_order;
  auto& m = image_;
  m.fill(0);
  m[reg::map_version] = reg::map_version_value;
  m[reg::test_u16] = reg::test_u16_value;
  put_u32(pair_at(m, reg::test_u32), reg::test_u32_value, order);
  put_f32(pair_at(m, reg::test_f32), reg::test_f32_value, order);
  const auto& s = snapshot_;
  FaultTable faults = s.faults;
  faults.set(FaultCode::plc_watchdog, watchdog_was_expired_ || s.faults.is_active(FaultCode::plc_watchdog),
             watchdog_expiries_ + s.faults.occurrences(FaultCode::plc_watchdog));
  const InspectionResult& shown = fifo_size_ > 0 ? fifo_[fifo_head_] : last_result_;
  std::uint16_t st = 0;
  auto set = [&st](StatusBit b, bool on) { if (on) st = static_cast<std::uint16_t>(st | bit(b)); };
  set(StatusBit::ready, s.ready);
  set(StatusBit::online, s.online);
  set(StatusBit::busy, s.busy || recipe_in_progress_ || recipe_pending_.has_value());
  set(StatusBit::result_valid, fifo_size_ > 0);
  set(StatusBit::last_part_passed, fifo_size_ > 0 && shown.verdict == Verdict::accept);
  set(StatusBit::fault, faults.any());
  set(StatusBit::recipe_change_done, recipe_done_);
  set(StatusBit::recipe_change_failed, recipe_failed_);
  set(StatusBit::reject_armed, s.reject_armed);
  set(StatusBit::reject_confirm_fault, faults.is_active(FaultCode::reject_confirm));
  set(StatusBit::results_overrun, overrun_);
  set(StatusBit::plc_watchdog_expired, watchdog_was_expired_);
  set(StatusBit::reject_inhibited, (levels_taken_ & bit(ControlBit::reject_inhibit)) != 0);
  set(StatusBit::safe_state, s.safe_state);
  m[reg::status] = st;
  m[reg::ack] = ack_;
  m[reg::fault_code] = static_cast<std::uint16_t>(faults.first_active());
  m[reg::active_recipe] = s.active_recipe;
  m[reg::heartbeat] = heartbeat_;
  m[reg::results_pending] = static_cast<std::uint16_t>(fifo_size_);
  put_u32(pair_at(m, reg::inspection_sequence), s.sequence, order);
  put_u32(pair_at(m, reg::result_sequence), shown.sequence, order);
  m[reg::result_verdict] = static_cast<std::uint16_t>(shown.verdict);
  m[reg::result_reason] = static_cast<std::uint16_t>(shown.reason);
  put_f32(pair_at(m, reg::result_score), shown.score, order);
  put_f32(pair_at(m, reg::result_x_mm), shown.x_mm, order);
  put_f32(pair_at(m, reg::result_y_mm), shown.y_mm, order);
  put_f32(pair_at(m, reg::result_angle_deg), shown.angle_deg, order);
  put_u32(pair_at(m, reg::result_processing_us), shown.processing_time_us, order);
  put_u32(pair_at(m, reg::result_belt_0p1mm), belt_0p1mm(shown.belt_at_capture_mm), order);
  const auto& c = s.counters;
  const std::pair<std::uint16_t, std::uint32_t> counts[] = {
      {reg::count_total, c.total}, {reg::count_accepts, c.accepts}, {reg::count_rejects, c.rejects},
      {reg::count_no_match, c.no_match}, {reg::count_low_score, c.low_score},
      {reg::count_defect, c.defect}, {reg::count_size, c.size},
      {reg::count_not_inspected, c.not_inspected}, {reg::count_rejects_fired, c.rejects_fired},
      {reg::count_rejects_confirmed, c.rejects_confirmed},
      {reg::count_confirm_faults, c.confirm_faults},
      {reg::count_results_overrun, overrun_count_}};
  for (const auto& [address, value] : counts) put_u32(pair_at(m, address), value, order);
  put_f32(pair_at(m, reg::belt_speed_mm_s), s.belt_speed_mm_s, order);
  m[reg::fault_bits] = faults.bits();
  m[reg::fault_code_count_reg] = static_cast<std::uint16_t>(fault_code_count);
  for (std::size_t i = 0; i < fault_code_count; ++i)
    put_u32(pair_at(m, static_cast<std::uint16_t>(reg::count_faults + 2 * i)), faults.count[i], order);
  put_u32(pair_at(m, reg::count_reject_inhibit_changes), inhibit_changes_, order);
  put_u32(pair_at(m, reg::count_writes_refused), writes_refused_, order);
  m[reg::head_state] = static_cast<std::uint16_t>(s.head.state);
  put_f32(pair_at(m, reg::head_pan_deg), s.head.pan_deg, order);
  put_f32(pair_at(m, reg::head_tilt_deg), s.head.tilt_deg, order);
  put_u32(pair_at(m, reg::head_followed_sequence), s.head.followed_sequence, order);
}

std::size_t PlcMap::execute(const modbus::Request& request, TimeNs now,
                            std::span<std::uint8_t, modbus::max_adu_bytes> reply) {
  using modbus::Function;
  const std::uint16_t a = request.address, n = request.quantity;
  switch (request.function) {
    case Function::read_input_registers:
      refresh(now);
      return modbus::read_reply(request, std::span(image_).subspan(a, n), reply);
    case Function::read_holding_registers:
      refresh(now);
      if (a >= reg::mirror_base)
        return modbus::read_reply(request, std::span(image_).subspan(a - reg::mirror_base, n), reply);
      return modbus::read_reply(request, std::span(holding_).subspan(a, n), reply);
    case Function::write_single_register:
    case Function::write_multiple_registers:
      if (const auto refused = refuse_write(request)) {
        ++writes_refused_;
        refresh(now);
        const auto e = modbus::exception_reply(request.transaction_id, request.unit_id,
                                               static_cast<std::uint8_t>(request.function), *refused);
        std::copy(e.begin(), e.end(), reply.begin());
        return e.size();
      }
      apply_write(request, now);
      refresh(now);
      return modbus::write_reply(request, reply);
  }
  return 0;
}

modbus::RequestPolicy PlcMap::policy(bool writes_allowed) const {
  modbus::RequestPolicy p;
  p.unit_id = config_.unit_id;
  p.input_readable = {{0, reg::input_count}};
  p.holding_readable = {{0, reg::holding_count}, {reg::mirror_base, reg::input_count}};
  p.holding_writable = {{0, reg::holding_count}};
  p.writes_allowed = writes_allowed;
  return p;
}

}  // namespace plc_io
