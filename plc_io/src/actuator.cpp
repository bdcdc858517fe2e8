#include "plc_io/actuator.hpp"

#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

namespace plc_io {
namespace {
constexpr TimeNs never = std::numeric_limits<TimeNs>::max();

// When the reach crosses `target_mm` between samples a and b (linear in between).
TimeNs crossing_time(const BeltSample& a, const BeltSample& b, double target_mm, TimeNs lead_ns) {
  const double from = reach_mm(a, lead_ns);
  const double span = reach_mm(b, lead_ns) - from;
  if (span <= 0 || b.time <= a.time) return b.time;
  const double f = std::clamp((target_mm - from) / span, 0.0, 1.0);
  return a.time + static_cast<TimeNs>(std::ceil(f * static_cast<double>(b.time - a.time)));
}
}  // namespace

Actuator::Actuator(RejectOutput& output, Clock& clock, ActuatorConfig config, BeltPosition* belt)
    : output_(output), clock_(clock), config_(config), belt_(belt) {}

Actuator::~Actuator() { stop(); }

void Actuator::schedule_at_time(TimeNs at, std::uint32_t part_id) {
  {
    std::lock_guard lock(mutex_);
    queue_.push_back({at, std::nullopt, part_id});
  }
  wake_.notify_one();
}

void Actuator::schedule_at_travel(double travel_mm, std::uint32_t part_id, TimeNs lead_ns) {
  {
    std::lock_guard lock(mutex_);
    queue_.push_back({0, travel_mm, part_id, lead_ns});
  }
  wake_.notify_one();
}

void Actuator::set_inhibit(bool inhibit) {
  std::lock_guard lock(mutex_);
  inhibit_ = inhibit;
}

std::vector<FiredPulse> Actuator::take_fired() {
  std::lock_guard lock(mutex_);
  return std::exchange(fired_, {});
}

std::size_t Actuator::pending() const {
  std::lock_guard lock(mutex_);
  return queue_.size();
}

std::uint64_t Actuator::inhibited() const {
  std::lock_guard lock(mutex_);
  return inhibited_;
}

void Actuator::fire(const Entry& e, TimeNs scheduled) {
  {
    std::lock_guard lock(mutex_);
    if (inhibit_) {
      ++inhibited_;
      return;
    }
  }
  FiredPulse p;
  p.part_id = e.part_id;
  p.scheduled = scheduled;
  p.fired = clock_.now();
  p.status = output_.pulse(p.fired, config_.pulse_ns);
  std::lock_guard lock(mutex_);
  fired_.push_back(std::move(p));
}

std::size_t Actuator::fire_due(TimeNs until) {
  if (belt_ == nullptr || !have_sample_ || last_sample_.time >= until) return fire_due_step(until);
  std::size_t fired = 0;
  for (TimeNs t = last_sample_.time;;) {
    t = std::min(until, t + config_.belt_poll_ns);
    fired += fire_due_step(t);
    if (t >= until) return fired;
  }
}

std::size_t Actuator::fire_due_step(TimeNs until) {
  BeltSample now_sample{};
  const bool use_belt = belt_ != nullptr && belt_->read(until, now_sample).ok();
  const BeltSample prev = have_sample_ ? last_sample_ : now_sample;
  std::size_t fired = 0;
  for (;;) {
    Entry e;
    TimeNs t = never;
    {
      std::lock_guard lock(mutex_);
      std::size_t best = queue_.size();
      for (std::size_t i = 0; i < queue_.size(); ++i) {
        TimeNs ti = never;
        if (!queue_[i].travel_mm) ti = queue_[i].at <= until ? queue_[i].at : never;
        else if (use_belt && reach_mm(now_sample, queue_[i].lead_ns) >= *queue_[i].travel_mm)
          ti = crossing_time(prev, now_sample, *queue_[i].travel_mm, queue_[i].lead_ns);
        if (ti < t) {
          t = ti;
          best = i;
        }
      }
      if (best == queue_.size()) break;
      e = queue_[best];
      queue_.erase(queue_.begin() + static_cast<std::ptrdiff_t>(best));
    }
    clock_.sleep_until(t);
    fire(e, t);
    ++fired;
  }
  if (use_belt) {
    last_sample_ = now_sample;
    have_sample_ = true;
  } else if (have_sample_) {
    last_sample_.time = until;  // a failed read is not re-stepped
  }
  return fired;
}

void Actuator::start() {
  {
    std::lock_guard lock(mutex_);
    if (running_) return;
    running_ = true;
  }
  thread_ = std::thread([this] { run(); });
  if (config_.try_realtime_priority) {
    sched_param sp{};
    sp.sched_priority = 80;
    realtime_ = pthread_setschedparam(thread_.native_handle(), SCHED_FIFO, &sp) == 0;  // else runs as is
  }
}

void Actuator::stop() {
  {
    std::lock_guard lock(mutex_);
    running_ = false;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
}

// Predicts the earliest entry's time: time entries directly, travel entries from the belt's
// travel and speed in `belt` (never when it is stopped or unknown). `index` is that entry.
std::optional<TimeNs> Actuator::next_time_due(TimeNs now, const BeltSample* belt, std::size_t& index) {
  TimeNs best = never;
  for (std::size_t i = 0; i < queue_.size(); ++i) {
    TimeNs t = never;
    if (!queue_[i].travel_mm) t = queue_[i].at;
    else if (belt) {
      // Remaining travel at the belt's speed; when the reach has already passed the point, the
      // instant it passed it (in the past: the pulse goes at once and its lateness is the truth,
      // not zero).
      const double remaining_mm = *queue_[i].travel_mm - reach_mm(*belt, queue_[i].lead_ns);
      if (belt->speed_mm_s > 0) t = now + static_cast<TimeNs>(remaining_mm / belt->speed_mm_s * 1e9);
      else if (remaining_mm <= 0) t = now;
    }
    if (t < best) {
      best = t;
      index = i;
    }
  }
  if (best == never) return std::nullopt;
  return best;
}

void Actuator::run() {
  pthread_setname_np(pthread_self(), "actuation");
  std::unique_lock lock(mutex_);
  while (running_) {
    if (queue_.empty()) {
      wake_.wait_for(lock, std::chrono::milliseconds(10));
      continue;
    }
    const TimeNs now = clock_.now();
    const bool has_travel = std::any_of(queue_.begin(), queue_.end(), [](const Entry& e) { return e.travel_mm.has_value(); });
    BeltSample sample{};
    bool have_belt = false;
    if (has_travel && belt_ != nullptr) {
      lock.unlock();  // a belt read may be I/O (a Modbus counter): not under the queue's lock
      have_belt = belt_->read(now, sample).ok();
      lock.lock();
      if (!running_ || queue_.empty()) continue;
    }
    std::size_t index = 0;
    const auto due = next_time_due(now, have_belt ? &sample : nullptr, index);
    const bool travel = due && queue_[index].travel_mm.has_value();
    const TimeNs wait = due ? *due - now - config_.fine_sleep_ns : config_.belt_poll_ns;
    if (!due || wait > 0) {
      // Coarse wait, woken early by a new entry; travel entries re-read the belt every poll.
      const TimeNs w = travel || !due ? std::min(wait, config_.belt_poll_ns) : wait;
      wake_.wait_for(lock, std::chrono::nanoseconds(std::max<TimeNs>(w, 100'000)));
      continue;
    }
    const Entry e = queue_[index];
    queue_.erase(queue_.begin() + static_cast<std::ptrdiff_t>(index));
    lock.unlock();
    clock_.sleep_until_spinning(*due, config_.spin_ns);  // the last stretch: one absolute-time sleep
    fire(e, *due);
    lock.lock();
  }
}

}  // namespace plc_io
