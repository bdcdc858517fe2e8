#pragma once
// The operator's screen: a web HMI served by the cell (cpp-httplib) on threads of its own, at a
// lower priority than the line's. Pages: live view, counters and the reject rate, reject gallery
// and event search, recipes (list, switch, counter reset, the changes made); the fault banner on
// every page; /metrics for Prometheus. Every asset is served by the cell (docs/hmi.md). It reads
// only the live feed's snapshots and the records; what it asks of the loop goes through the
// mailbox, so the frame loop never waits for a browser.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "cell/services/hmi_auth.hpp"
#include "cell/services/live_feed.hpp"
#include "cell/services/loop_mailbox.hpp"
#include "cell/services/metrics.hpp"
#include "cell/services/recipe_control.hpp"
#include "cell/services/records_view.hpp"
#include "plc_io/device.hpp"

namespace cell::services {

struct WebConfig {
  std::string bind_address = "127.0.0.1";
  int port = 8080;                 // 0: any free port (tests)
  int threads = 16;                // browsers keep connections open: one thread each while they do
  int nice = 10;                   // the server's threads yield to the line's
  TokenConfig tokens;
  std::filesystem::path recipe_library;
  std::chrono::milliseconds loop_timeout{5000};  // how long a change waits for the loop to take it
};

// What the HMI may change, each run by the processing thread between frames.
struct WebActions {
  RecipeSwitcher* switcher = nullptr;                    // the one recipe-switching path
  // Returns the reply; `who` is recorded with the reset (the records' counter_reset event).
  std::function<std::string(CellLoop&, const std::string& who)> reset_counters;
  // A change made or refused, for the records (recipe switches are recorded by the switch's own
  // path, resets by the reset: only a refused change comes here).
  std::function<void(const ChangeRecord&)> log_refused;
};

class WebServer {
 public:
  WebServer(WebConfig config, const LiveFeed& feed, const RecordsView* records, LoopMailbox& mailbox, WebActions actions,
            std::function<std::optional<PublisherState>()> mqtt_state = {});
  ~WebServer();
  WebServer(const WebServer&) = delete;
  WebServer& operator=(const WebServer&) = delete;

  plc_io::IoStatus start();  // binds and starts serving
  void stop();
  int port() const { return port_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int port_ = 0;
};

// The live frame as the page shows it: grey turned to colour, each part's box (green accepted, red
// rejected, amber not judged yet) with its verdict and score, defects outlined. JPEG.
std::vector<unsigned char> render_live_frame(const LiveFrame& frame);

}  // namespace cell::services
