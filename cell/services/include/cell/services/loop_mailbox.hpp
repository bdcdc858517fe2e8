#pragma once
// Work another thread asks of the running loop (the HMI's recipe switch, its counter reset), handed
// to the processing thread, which takes it between frames and never waits for the asker. The
// asker waits, for a bounded time, for the reply.
#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <exception>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "cell/services/control_channel.hpp"

namespace cell::services {

template <class Target>
class BasicMailbox {
 public:
  using Work = std::function<std::string(Target&)>;

  // Waits up to `timeout` for the target's thread to start `work`; nullopt when it did not start
  // it by then (it is then withdrawn and never runs). Once started, it is waited for to its end:
  // its reply says what it did.
  std::optional<std::string> post(Work work, std::chrono::milliseconds timeout) {
    auto job = std::make_shared<Job>();
    job->work = std::move(work);
    std::unique_lock lock(mutex_);
    jobs_.push_back(job);
    if (!changed_.wait_for(lock, timeout, [&] { return job->started; })) {
      jobs_.erase(std::remove(jobs_.begin(), jobs_.end(), job), jobs_.end());
      return std::nullopt;
    }
    changed_.wait(lock, [&] { return job->done; });
    return job->reply;
  }

  // The target's thread (the processing thread, between frames): runs what is waiting.
  void service(Target& target) {
    for (;;) {
      std::shared_ptr<Job> job;
      {
        std::lock_guard lock(mutex_);
        if (jobs_.empty()) return;
        job = jobs_.front();
        jobs_.pop_front();
        job->started = true;
      }
      changed_.notify_all();
      std::string reply;
      try {
        reply = job->work(target);
      } catch (const std::exception& e) {
        reply = std::string("error: ") + e.what();  // the asker hears it; the loop goes on
      }
      {
        std::lock_guard lock(mutex_);
        job->reply = std::move(reply);
        job->done = true;
      }
      changed_.notify_all();
    }
  }

 private:
  struct Job {
    Work work;
    bool started = false, done = false;
    std::string reply;
  };
  std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<std::shared_ptr<Job>> jobs_;
};

using LoopMailbox = BasicMailbox<CellLoop>;

}  // namespace cell::services
