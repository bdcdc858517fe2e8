#pragma once
// Work another thread asks of the running loop (the HMI's recipe switch, its counter reset), handed
// to the processing thread, which takes it between frames and never waits for the asker. The
// asker waits, for a bounded time, for the reply.
#include <chrono>
#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "cell/services/control_channel.hpp"

namespace cell::services {

class LoopMailbox {
 public:
  // Waits up to `timeout` for the loop to run `work`; nullopt when it did not start it by then (it
  // is then withdrawn and never runs). Any thread but the processing one.
  std::optional<std::string> post(ControlWork work, std::chrono::milliseconds timeout);
  // The processing thread, between frames: runs what is waiting.
  void service(CellLoop& loop);

 private:
  struct Job {
    ControlWork work;
    bool started = false, done = false;
    std::string reply;
  };
  std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<std::shared_ptr<Job>> jobs_;
};

}  // namespace cell::services
