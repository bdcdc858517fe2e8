#pragma once
// The operator's local control channel to a running cell: a Unix-domain stream socket (mode 0660,
// so only the cell's user and group may command it) speaking one request line, one reply line.
// Clients are served one after another on the channel's own thread; the work a request asks of
// the cell is handed to the processing thread, which takes it between frames and never waits for
// a client.
#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "plc_io/device.hpp"

namespace cell::line {
class CellLoop;
}

namespace cell::services {

using line::CellLoop;

// The socket file's mode from the moment it exists: the cell's user and group may connect.
inline constexpr unsigned control_socket_mode = 0660;

struct ControlConfig {
  std::string socket_path;
  std::size_t max_request_bytes = 256;  // one line, newline included
  int request_timeout_ms = 2000;        // a client has this long to send its line
  int answer_timeout_ms = 5000;         // the cell has this long to take the request
  int reply_timeout_ms = 2000;          // a client has this long to take the reply
};

// What a request asks of the cell, run on the processing thread; returns the reply line.
using ControlWork = std::function<std::string(CellLoop& loop)>;
// Reads one request line (newline stripped) on the channel's thread, where slow preparation (a
// recipe load) belongs, and returns the work for the processing thread or, as a string, the reply
// to give at once (a malformed request, a recipe that does not load).
struct ControlDecision {
  ControlWork work;        // run between frames when set
  std::string immediate;   // the reply when work is empty
};
using ControlHandler = std::function<ControlDecision(const std::string& request)>;

class ControlServer {
 public:
  ControlServer(ControlConfig config, ControlHandler handler);
  ~ControlServer();
  ControlServer(const ControlServer&) = delete;
  ControlServer& operator=(const ControlServer&) = delete;

  // Binds the socket (a stale one left by a dead cell is replaced; a live one, or a path that is
  // not a socket, is refused) and starts serving.
  plc_io::IoStatus start();
  // Stops serving, answers a waiting client that the cell stopped, removes the socket file.
  void stop();
  // Called by the processing thread between frames: runs the request waiting, if any. Never
  // waits for the channel's thread.
  void service(CellLoop& loop);

 private:
  enum class Stage { idle, waiting, running, done };
  void serve();
  void serve_client(int fd);
  std::string hand_to_cell(ControlWork work);

  ControlConfig config_;
  ControlHandler handler_;
  int listen_fd_ = -1;
  std::atomic<bool> stopping_{false};
  std::thread thread_;
  std::mutex mutex_;
  std::condition_variable changed_;
  Stage stage_ = Stage::idle;  // guarded by mutex_
  ControlWork work_;           // guarded by mutex_
  std::string reply_;          // guarded by mutex_
};

// The client side: sends `request` and returns the cell's reply line, or nullopt with `why` set
// when the cell cannot be reached or does not answer within `timeout_ms`.
std::optional<std::string> request_control(const std::string& socket_path, const std::string& request,
                                            int timeout_ms, std::string& why);

}  // namespace cell::services
