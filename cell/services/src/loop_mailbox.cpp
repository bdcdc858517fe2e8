#include "cell/services/loop_mailbox.hpp"

#include <algorithm>
#include <exception>

namespace cell::services {

std::optional<std::string> LoopMailbox::post(ControlWork work, std::chrono::milliseconds timeout) {
  auto job = std::make_shared<Job>();
  job->work = std::move(work);
  std::unique_lock lock(mutex_);
  jobs_.push_back(job);
  // Once started, a job is waited for to its end: its reply says what it did.
  if (!changed_.wait_for(lock, timeout, [&] { return job->started; })) {
    jobs_.erase(std::remove(jobs_.begin(), jobs_.end(), job), jobs_.end());
    return std::nullopt;
  }
  changed_.wait(lock, [&] { return job->done; });
  return job->reply;
}

void LoopMailbox::service(CellLoop& loop) {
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
      reply = job->work(loop);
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

}  // namespace cell::services
