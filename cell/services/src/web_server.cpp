#include "cell/services/web_server.hpp"

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <condition_variable>
#include <deque>
#include <thread>

#include <httplib.h>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "plc_io/log.hpp"
#include "recipes/library.hpp"
#include "web_assets.hpp"

namespace cell::services {
namespace {

using nlohmann::json;

// httplib's task queue, with workers at a lower priority than the line's threads: a burst of
// browsers takes the CPU the loop leaves, not the loop's.
class NiceTaskQueue final : public httplib::TaskQueue {
 public:
  NiceTaskQueue(int threads, int nice) {
    for (int i = 0; i < threads; ++i) workers_.emplace_back([this, nice] { work(nice); });
  }
  void enqueue(std::function<void()> fn) override {
    {
      std::lock_guard lock(mutex_);
      jobs_.push_back(std::move(fn));
    }
    ready_.notify_one();
  }
  void shutdown() override {
    {
      std::lock_guard lock(mutex_);
      stopping_ = true;
    }
    ready_.notify_all();
    for (auto& t : workers_) t.join();
  }

 private:
  void work(int nice) {
    // Linux: a thread's nice value is its own (setpriority on its thread id).
    setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), nice);
    for (;;) {
      std::function<void()> fn;
      {
        std::unique_lock lock(mutex_);
        ready_.wait(lock, [&] { return stopping_ || !jobs_.empty(); });
        if (jobs_.empty()) return;
        fn = std::move(jobs_.front());
        jobs_.pop_front();
      }
      fn();
    }
  }
  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable ready_;
  std::deque<std::function<void()>> jobs_;
  bool stopping_ = false;
};

const cv::Scalar kAccept(60, 200, 60), kReject(50, 50, 230), kPending(0, 190, 255), kDefect(230, 60, 230);

std::vector<unsigned char> jpeg(const cv::Mat& bgr) {
  std::vector<unsigned char> out;
  cv::imencode(".jpg", bgr, out, {cv::IMWRITE_JPEG_QUALITY, 80});
  return out;
}

cv::Mat colour(const cv::Mat& image) {
  cv::Mat bgr;
  if (image.channels() == 1) cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
  else bgr = image.clone();
  return bgr;
}

void label(cv::Mat& img, const std::string& text, cv::Point at, const cv::Scalar& c) {
  int base = 0;
  const cv::Size sz = cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, 0.4, 1, &base);
  at.y = std::max(at.y, sz.height + 2);
  cv::rectangle(img, cv::Rect(at.x, at.y - sz.height - 2, sz.width + 4, sz.height + base + 2), cv::Scalar(0, 0, 0), cv::FILLED);
  cv::putText(img, text, at + cv::Point(2, 0), cv::FONT_HERSHEY_SIMPLEX, 0.4, c, 1, cv::LINE_AA);
}

// Query parameters: a number, or nothing; a bad one is refused naming it.
std::optional<double> number_param(const httplib::Request& req, const char* name) {
  if (!req.has_param(name) || req.get_param_value(name).empty()) return std::nullopt;
  const std::string v = req.get_param_value(name);
  std::size_t used = 0;
  double d = 0;
  try {
    d = std::stod(v, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != v.size() || !std::isfinite(d)) throw std::invalid_argument(fmt::format("parameter {}: expected a number, got '{}'", name, v));
  return d;
}

std::optional<std::string> text_param(const httplib::Request& req, const char* name) {
  if (!req.has_param(name) || req.get_param_value(name).empty()) return std::nullopt;
  return req.get_param_value(name);
}

TimeRange range_of(const httplib::Request& req) { return {number_param(req, "from"), number_param(req, "to")}; }

json counters_json(const line::Counters& c) {
  json by = json::object();
  for (std::size_t i = 1; i < line::kReasonCount; ++i) by[line::to_string(static_cast<line::Reason>(i))] = c.rejected_by_reason[i];
  return {{"frames", c.frames}, {"camera_faults", c.camera_faults}, {"parts", c.parts}, {"accepted", c.accepted},
          {"rejected", c.rejected}, {"rejected_by_reason", by}, {"rejects_fired", c.rejects_fired},
          {"rejects_confirmed", c.rejects_confirmed}, {"rejects_unconfirmed", c.rejects_unconfirmed},
          {"recipe_switches", c.recipe_switches}, {"frames_dropped", c.frames_dropped}, {"timing_faults", c.timing_faults}};
}

json status_json(const LiveStatus* s, const std::optional<PublisherState>& mqtt) {
  if (s == nullptr) return {{"version", 0}, {"running", false}, {"faults", json::array()}};
  json faults = json::array();
  for (const FaultNotice& f : s->faults)
    faults.push_back({{"code", f.code}, {"plc_code", f.plc_code}, {"title", f.title}, {"what_to_do", f.what_to_do},
                      {"since_unix_ms", f.since_unix_ms}});
  json j{{"version", s->version}, {"published_unix_ms", s->published_unix_ms}, {"cell", s->cell}, {"running", s->running},
         {"counters", counters_json(s->counters)}, {"recipe", s->recipe}, {"recipe_number", s->recipe_number},
         {"safe_state", s->safe_state}, {"camera_ok", s->camera_ok}, {"belt_speed_mm_s", s->belt_speed_mm_s},
         {"frame_rate_hz", s->frame_rate_hz}, {"faults", faults}};
  j["plc"] = s->plc ? json{{"online", s->plc->online}, {"watchdog_expired", s->plc->watchdog_expired},
                           {"connections", s->plc->connections}} : json(nullptr);
  // The head as the PLC's inputs 82-88 show it; null when the cell has none.
  const plc_io::HeadPublished& h = s->head;
  j["head"] = h.state == plc_io::HeadStateCode::none ? json(nullptr)
              : json{{"state", to_string(h.state)}, {"state_code", static_cast<int>(h.state)}, {"pan_deg", h.pan_deg},
                     {"tilt_deg", h.tilt_deg}, {"followed_sequence", h.followed_sequence}};
  j["mqtt"] = mqtt ? json{{"connected", mqtt->connected}, {"queued", mqtt->queued}, {"published", mqtt->published}} : json(nullptr);
  return j;
}

json event_json(const EventRow& e) {
  json j{{"seq", e.seq}, {"recipe", e.recipe}, {"time_unix_s", e.time_unix_s}, {"verdict", e.verdict}, {"reason", e.reason},
         {"score", e.score}, {"defects", e.defects}, {"defect_area_mm2", e.defect_area_mm2},
         {"size_along_mm", e.size_along_mm}, {"size_across_mm", e.size_across_mm}};
  j["processing_ms"] = e.processing_ms ? json(*e.processing_ms) : json(nullptr);
  return j;
}

void reply_json(httplib::Response& res, const json& j, int status = 200) {
  res.status = status;
  res.set_header("Cache-Control", "no-store");
  res.set_content(j.dump(), "application/json");
}

void reply_error(httplib::Response& res, int status, const std::string& why) { reply_json(res, {{"error", why}}, status); }

std::string bearer_token(const httplib::Request& req) {
  const std::string h = req.get_header_value("Authorization");
  constexpr std::string_view kBearer = "Bearer ";
  return h.rfind(kBearer, 0) == 0 ? h.substr(kBearer.size()) : "";
}

}  // namespace

std::vector<unsigned char> render_live_frame(const LiveFrame& f) {
  cv::Mat img = colour(f.image);
  for (const line::PartOverlay& p : f.parts) {
    const cv::Scalar c = !p.judged ? kPending : p.verdict.accept ? kAccept : kReject;
    cv::rectangle(img, p.box_px, c, 2);
    for (const cv::Rect& d : p.defects_px) cv::rectangle(img, d, kDefect, 2);
    const std::string text = !p.judged ? fmt::format("part {}", p.part_id)
                             : p.verdict.accept ? fmt::format("#{} OK {:.2f}", p.sequence, p.score)
                                                : fmt::format("#{} {} {:.2f}", p.sequence, line::to_string(p.verdict.reason), p.score);
    label(img, text, {p.box_px.x, p.box_px.y - 4}, c);
  }
  label(img, fmt::format("frame {}", f.camera_sequence), {4, img.rows - 6}, cv::Scalar(255, 255, 255));
  return jpeg(img);
}

struct WebServer::Impl {
  WebConfig config;
  const LiveFeed& feed;
  const RecordsView* records;
  LoopMailbox& mailbox;
  WebActions actions;
  std::function<std::optional<PublisherState>()> mqtt_state;
  httplib::Server server;
  std::thread thread;
  std::mutex cache_mutex;
  std::uint64_t cached_number = 0;
  std::shared_ptr<const std::string> cached_jpeg;

  Impl(WebConfig c, const LiveFeed& f, const RecordsView* r, LoopMailbox& m, WebActions a,
       std::function<std::optional<PublisherState>()> mq)
      : config(std::move(c)), feed(f), records(r), mailbox(m), actions(std::move(a)), mqtt_state(std::move(mq)) {}

  std::optional<PublisherState> mqtt() const { return mqtt_state ? mqtt_state() : std::nullopt; }

  // The JPEG of the latest frame, drawn once per frame however many browsers ask.
  std::pair<std::shared_ptr<const std::string>, std::shared_ptr<const LiveFrame>> live_jpeg() {
    auto frame = feed.frame();
    if (!frame) return {nullptr, nullptr};
    std::lock_guard lock(cache_mutex);
    if (frame->number != cached_number || !cached_jpeg) {
      const auto bytes = render_live_frame(*frame);
      cached_jpeg = std::make_shared<const std::string>(bytes.begin(), bytes.end());
      cached_number = frame->number;
    }
    return {cached_jpeg, frame};
  }

  bool need_records(httplib::Response& res) const {
    if (records != nullptr) return true;
    reply_error(res, 404, "records are not kept: the line file sets no records.db");
    return false;
  }

  // Who asks, as the logs and the records name them: the token's role and where from.
  std::string who_of(const httplib::Request& req) const {
    const std::optional<Role> role = role_of(config.tokens, bearer_token(req));
    return std::string(role ? to_string(*role) : "unknown") + " (" + (req.remote_addr.empty() ? "?" : req.remote_addr) + ")";
  }

  // A change: the token's role, then the work on the loop, then the record of who did what.
  void change(const httplib::Request& req, httplib::Response& res, const std::string& what,
              const std::function<std::optional<ControlWork>(std::string& why)>& prepare) {
    const std::optional<Role> role = role_of(config.tokens, bearer_token(req));
    const std::string from = req.remote_addr.empty() ? "?" : req.remote_addr;
    auto log = plc_io::logger("hmi");
    if (!role) {
      log->warn("{} refused: no valid operator or maintenance token (from {})", what, from);
      note(ChangeRecord{static_cast<double>(unix_ms_now()) / 1000.0, "unknown (" + from + ")", kRefusedChange,
                        what + ": refused: no valid token", false});
      reply_error(res, 403, what + ": refused: the operator's or maintenance's token is needed");
      return;
    }
    const std::string who = who_of(req);
    std::string why;
    const std::optional<ControlWork> work = prepare(why);
    std::optional<std::string> reply;
    if (work) reply = mailbox.post(*work, config.loop_timeout);
    if (work && !reply) why = "the cell did not take the request in time (between batches, or stopped)";
    const bool done = reply && reply->rfind("refused", 0) != 0 && reply->rfind("error", 0) != 0;
    const std::string detail = reply ? *reply : "refused: " + why;
    log->info("{} by {}: {}", what, who, detail);
    if (!done) note(ChangeRecord{static_cast<double>(unix_ms_now()) / 1000.0, who, kRefusedChange, what + ": " + detail, false});
    reply_json(res, {{"done", done}, {"who", who}, {"reply", detail}}, done ? 200 : 409);
  }

  void note(const ChangeRecord& c) {
    if (!actions.log_refused) return;
    try {
      actions.log_refused(c);
    } catch (const std::exception& e) {
      plc_io::logger("hmi")->error("change not recorded: {}", e.what());
    }
  }

  void routes();
  void page_routes();
  void record_routes();
  void change_routes();
};

void WebServer::Impl::page_routes() {
  for (const WebAsset& a : web_assets()) {
    const std::string path(a.path);
    server.Get(path, [a](const httplib::Request&, httplib::Response& res) {
      res.set_content(std::string(a.body), std::string(a.content_type));
    });
  }
  server.Get("/", [](const httplib::Request&, httplib::Response& res) { res.set_redirect("/live"); });
  server.Get("/api/status", [this](const httplib::Request&, httplib::Response& res) {
    reply_json(res, status_json(feed.status().get(), mqtt()));
  });
  server.Get("/metrics", [this](const httplib::Request&, httplib::Response& res) {
    res.set_content(prometheus_text(feed.status().get(), mqtt()), "text/plain; version=0.0.4; charset=utf-8");
  });
  server.Get("/api/frame.jpg", [this](const httplib::Request&, httplib::Response& res) {
    const auto [bytes, frame] = live_jpeg();
    if (!bytes) return reply_error(res, 404, "no frame yet");
    res.set_header("Cache-Control", "no-store");
    res.set_header("X-Capture-Unix-Ms", std::to_string(frame->capture_unix_ms));
    res.set_header("X-Frame-Number", std::to_string(frame->number));
    res.set_content(*bytes, "image/jpeg");
  });
}

void WebServer::Impl::record_routes() {
  server.Get("/api/counters", [this](const httplib::Request& req, httplib::Response& res) {
    if (!need_records(res)) return;
    const auto by = grouping_from(req.has_param("by") ? req.get_param_value("by") : "shift");
    if (!by) return reply_error(res, 400, "parameter by: expected shift, recipe or reason");
    json rows = json::array();
    for (const CounterRow& r : records->counters(*by, range_of(req)))
      rows.push_back({{"key", r.key}, {"parts", r.parts}, {"accepted", r.accepted}, {"rejected", r.rejected},
                      {"first_unix_s", r.first_unix_s}});
    reply_json(res, {{"by", req.has_param("by") ? req.get_param_value("by") : "shift"}, {"rows", rows}});
  });
  server.Get("/api/rate", [this](const httplib::Request& req, httplib::Response& res) {
    if (!need_records(res)) return;
    const double bucket = number_param(req, "bucket_s").value_or(60.0);
    if (bucket < 1 || bucket > 86400) return reply_error(res, 400, "parameter bucket_s: expected 1 .. 86400");
    json rows = json::array();
    for (const RateBucket& b : records->reject_rate(range_of(req), bucket))
      rows.push_back({{"start_unix_s", b.start_unix_s}, {"parts", b.parts}, {"rejected", b.rejected}, {"recipes", b.recipes}});
    reply_json(res, {{"bucket_s", bucket}, {"buckets", rows}});
  });
  server.Get("/api/events", [this](const httplib::Request& req, httplib::Response& res) {
    if (!need_records(res)) return;
    EventSearch q;
    q.range = range_of(req);
    q.reason = text_param(req, "reason");
    q.recipe = text_param(req, "recipe");
    q.verdict = text_param(req, "verdict");
    if (q.verdict && *q.verdict != "accept" && *q.verdict != "reject")
      return reply_error(res, 400, "parameter verdict: expected accept or reject");
    q.limit = static_cast<std::size_t>(std::clamp(number_param(req, "limit").value_or(100), 1.0, 1000.0));
    json rows = json::array();
    for (const EventRow& e : records->search(q)) {
      json j = event_json(e);
      j["picture"] = e.picture;
      rows.push_back(std::move(j));
    }
    reply_json(res, {{"events", rows}});
  });
  server.Get(R"(/api/picture/(\d+)\.jpg)", [this](const httplib::Request& req, httplib::Response& res) {
    if (!need_records(res)) return;
    const auto bytes = records->picture(std::stoull(req.matches[1].str()));
    if (!bytes) return reply_error(res, 404, "no picture kept for part " + req.matches[1].str());
    res.set_content(std::string(bytes->begin(), bytes->end()), "image/jpeg");
  });
  server.Get("/api/changes", [this](const httplib::Request&, httplib::Response& res) {
    json rows = json::array();
    if (records != nullptr)
      for (const ChangeRecord& c : records->changes(50))
        rows.push_back({{"time_unix_s", c.time_unix_s}, {"who", c.who}, {"what", c.what}, {"detail", c.detail}, {"done", c.done}});
    reply_json(res, {{"changes", rows}});
  });
}

void WebServer::Impl::change_routes() {
  server.Get("/api/recipes", [this](const httplib::Request&, httplib::Response& res) {
    json rows = json::array();
    for (const recipes::LibraryEntry& e : recipes::RecipeLibrary(config.recipe_library).list()) {
      json j{{"name", e.name}, {"loads", e.recipe.has_value()}};
      if (e.recipe) j.update({{"number", e.recipe->number}, {"description", e.recipe->description}});
      if (e.error) j["error"] = e.error->message();
      rows.push_back(std::move(j));
    }
    const auto s = feed.status();
    reply_json(res, {{"active", s ? s->recipe : ""}, {"recipes", rows}, {"tokens_configured", config.tokens.any()}});
  });
  server.Post("/api/recipes/switch", [this](const httplib::Request& req, httplib::Response& res) {
    const auto body = json::parse(req.body, nullptr, false);
    if (body.is_discarded() || !body.is_object() || !body.contains("recipe") || !body["recipe"].is_string() ||
        body["recipe"].get<std::string>().empty())
      return reply_error(res, 400, "POST /api/recipes/switch: expected a JSON object {\"recipe\": NAME or NUMBER}");
    const std::string which = body["recipe"].get<std::string>();
    change(req, res, "recipe switch to " + which, [&](std::string& why) -> std::optional<ControlWork> {
      if (actions.switcher == nullptr) {
        why = "no recipe switching in this cell";
        return std::nullopt;
      }
      // Loaded and built here, on the server's thread; only the swap waits for the frame loop.
      auto prepared = std::make_shared<PreparedRecipe>(actions.switcher->prepare(which));
      RecipeSwitcher* switcher = actions.switcher;
      const std::string who = "web " + who_of(req);
      return ControlWork([switcher, prepared, who](CellLoop& loop) { return switcher->apply(loop, std::move(*prepared), who).reply; });
    });
  });
  server.Post("/api/counters/reset", [this](const httplib::Request& req, httplib::Response& res) {
    change(req, res, "counter reset", [&](std::string& why) -> std::optional<ControlWork> {
      if (!actions.reset_counters) {
        why = "no counter reset in this cell";
        return std::nullopt;
      }
      const std::string who = "web " + who_of(req);
      auto reset = actions.reset_counters;
      return ControlWork([reset, who](CellLoop& loop) { return reset(loop, who); });
    });
  });
}

void WebServer::Impl::routes() {
  server.new_task_queue = [this] { return new NiceTaskQueue(config.threads, config.nice); };
  server.set_keep_alive_timeout(2);
  server.set_read_timeout(5, 0);
  server.set_write_timeout(5, 0);
  server.set_payload_max_length(64 * 1024);
  server.set_exception_handler([](const httplib::Request& req, httplib::Response& res, std::exception_ptr ep) {
    std::string why = "internal error";
    try {
      std::rethrow_exception(ep);
    } catch (const std::invalid_argument& e) {
      return reply_error(res, 400, req.method + " " + req.path + ": " + e.what());
    } catch (const std::exception& e) {
      why = e.what();
    } catch (...) {
    }
    plc_io::logger("hmi")->error("{} {}: {}", req.method, req.path, why);
    reply_error(res, 500, req.method + " " + req.path + ": " + why);
  });
  page_routes();
  record_routes();
  change_routes();
}

WebServer::WebServer(WebConfig config, const LiveFeed& feed, const RecordsView* records, LoopMailbox& mailbox, WebActions actions,
                     std::function<std::optional<PublisherState>()> mqtt_state)
    : impl_(std::make_unique<Impl>(std::move(config), feed, records, mailbox, std::move(actions), std::move(mqtt_state))) {
  impl_->routes();
}

WebServer::~WebServer() { stop(); }

plc_io::IoStatus WebServer::start() {
  const WebConfig& c = impl_->config;
  const int port = c.port == 0 ? impl_->server.bind_to_any_port(c.bind_address) : (impl_->server.bind_to_port(c.bind_address, c.port) ? c.port : -1);
  if (port <= 0)
    return plc_io::IoStatus::fail(plc_io::IoCode::config, fmt::format("hmi: cannot listen on {}:{}", c.bind_address, c.port));
  port_ = port;
  impl_->thread = std::thread([this] { impl_->server.listen_after_bind(); });
  return plc_io::IoStatus::success();
}

void WebServer::stop() {
  if (!impl_->thread.joinable()) return;
  impl_->server.stop();
  impl_->thread.join();
}

}  // namespace cell::services
