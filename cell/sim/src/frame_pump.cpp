#include "frame_pump.hpp"

#include <pthread.h>

#include <algorithm>
#include <chrono>
#include <cmath>

namespace cell::sim::detail {
namespace {
// Sprites are made this far ahead of the wall clock: more than the longest a burst of new parts
// takes to render, or the sprite thread is held off its core. At 2000 mm/s cans keep it about 90 %
// busy, so with 500 ms of lead a stall of a few hundred ms (two cores shared with the cell) left
// the frames thread rendering sprites itself and the camera behind. Two seconds is about 40 cans'
// sprites at that speed (a few MB).
constexpr plc_io::TimeNs kSpriteLeadNs = plc_io::ns_from_ms(2000);
constexpr auto kIdlePoll = std::chrono::milliseconds(2);
}  // namespace

FramePump::FramePump(Line& line, const plc_io::Clock& clock, int frames_ahead, plc_io::TimeNs max_late_ns)
    : line_(line),
      clock_(clock),
      frame_rate_hz_(line.frame_rate_hz()),
      frames_ahead_(static_cast<std::size_t>(std::max(frames_ahead, 1))),
      max_late_ns_(max_late_ns) {
  line_.prepare_sprites(0, kSpriteLeadNs);  // the first parts, before the run's clock starts
}

void FramePump::start() {
  if (frames_.joinable()) return;
  sprites_ = std::thread([this] { make_sprites(); });
  frames_ = std::thread([this] { make_frames(); });
}

FramePump::~FramePump() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  changed_.notify_all();
  if (frames_.joinable()) frames_.join();
  if (sprites_.joinable()) sprites_.join();
}

// As the camera under virtual time stamps it, so both modes show the same instants.
plc_io::TimeNs FramePump::exposure_of(std::uint64_t sequence) const {
  return static_cast<plc_io::TimeNs>(std::llround(static_cast<double>(sequence) * 1e9 / frame_rate_hz_));
}

// Started by a camera thread the cell runs at a real-time priority (loop.realtime_priority), the
// sprite thread takes one step below it: the simulated world still runs ahead of any busy process
// at normal priority, but the cell's own frame loop, at the priority itself, preempts it. At the same
// SCHED_FIFO priority the sprite thread, busy most of the time at 2000 mm/s, held the frame loop off
// its core for hundreds of ms.
namespace {
void below_the_cell() {
  int policy = 0;
  sched_param sp{};
  if (pthread_getschedparam(pthread_self(), &policy, &sp) != 0 || policy != SCHED_FIFO || sp.sched_priority <= 1) return;
  sp.sched_priority -= 1;
  pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
}
}  // namespace

void FramePump::make_sprites() {
  pthread_setname_np(pthread_self(), "sim-sprites");
  below_the_cell();
  std::unique_lock lock(mutex_);
  while (!stopping_ && !finished_) {
    lock.unlock();
    const plc_io::TimeNs now = clock_.now();
    const std::size_t made = line_.prepare_sprites(now, now + kSpriteLeadNs);
    lock.lock();
    if (made == 0) changed_.wait_for(lock, kIdlePoll);
  }
}

void FramePump::make_frames() {
  pthread_setname_np(pthread_self(), "sim-frames");
  const plc_io::TimeNs end = line_.end_time();
  for (std::uint64_t seq = 0;; ++seq) {
    {
      std::unique_lock lock(mutex_);
      changed_.wait(lock, [&] { return stopping_ || ready_.size() < frames_ahead_; });
      if (stopping_) return;
    }
    // Behind: the frames the renderer could not make in time are lost, as in a camera whose buffers
    // overran; it goes on with the next exposure still to come.
    const plc_io::TimeNs now = clock_.now();
    if (now - exposure_of(seq) > max_late_ns_) {
      const auto caught_up = static_cast<std::uint64_t>(std::ceil(plc_io::s_from_ns(now) * frame_rate_hz_));
      std::lock_guard lock(mutex_);
      dropped_ += caught_up - seq;
      seq = caught_up;
    }
    if (exposure_of(seq) > end) break;
    PumpedFrame f;
    f.sequence = seq;
    f.exposure = exposure_of(seq);
    line_.render(f.exposure, f.image);
    {
      std::lock_guard lock(mutex_);
      ready_.push_back(std::move(f));
    }
    changed_.notify_all();
  }
  {
    std::lock_guard lock(mutex_);
    finished_ = true;
  }
  changed_.notify_all();
}

std::optional<PumpedFrame> FramePump::next(plc_io::TimeNs deadline) {
  std::unique_lock lock(mutex_);
  for (;;) {
    if (!ready_.empty()) {
      PumpedFrame f = std::move(ready_.front());
      ready_.pop_front();
      lock.unlock();
      changed_.notify_all();
      return f;
    }
    if (finished_ || stopping_) return std::nullopt;
    const plc_io::TimeNs left = deadline - clock_.now();
    if (left <= 0) return std::nullopt;
    changed_.wait_for(lock, std::chrono::nanoseconds(std::min<plc_io::TimeNs>(left, plc_io::ns_from_ms(5))));
  }
}

bool FramePump::at_end() const {
  std::lock_guard lock(mutex_);
  return finished_ && ready_.empty();
}

std::uint64_t FramePump::dropped() const {
  std::lock_guard lock(mutex_);
  return dropped_;
}

}  // namespace cell::sim::detail
