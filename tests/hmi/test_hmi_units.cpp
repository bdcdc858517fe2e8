// The HMI's parts on their own: tokens and roles, the records view, the histograms and /metrics, the durable
// queue, the loop mailbox, the drawing of the live frame, and the line file's hmi keys.
#include <doctest/doctest.h>

#include <atomic>
#include <fstream>
#include <set>
#include <sstream>
#include <thread>

#include <opencv2/imgcodecs.hpp>

#include "cell/app/line_file.hpp"
#include "cell/camera/camera.hpp"
#include "cell/services/cell_faults.hpp"
#include "cell/services/durable_queue.hpp"
#include "cell/services/hmi_auth.hpp"
#include "cell/services/live_feed.hpp"
#include "cell/services/loop_mailbox.hpp"
#include "cell/services/metrics.hpp"
#include "cell/services/records_config.hpp"
#include "cell/services/records_view.hpp"
#include "cell/services/web_server.hpp"
#include "plc_io/belt_sources.hpp"
#include "plc_io/clock.hpp"
#include "recipes/library.hpp"

using namespace cell::services;

namespace {

std::filesystem::path fresh_dir(const std::string& name) {
  auto d = std::filesystem::temp_directory_path() / ("cell-hmi-" + name + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

// A loop handed its grabs by the test (as the frame threads hand them), on a virtual clock.
class HandFedCamera final : public cell::camera::Camera {
 public:
  std::string name() const override { return "hand-fed"; }
  plc_io::IoStatus open() override { return plc_io::IoStatus::success(); }
  void close() override {}
  cell::camera::CameraInfo info() const override { return {640, 480, 10.0}; }
  plc_io::IoStatus grab(cell::camera::Frame&, plc_io::TimeNs) override {
    return plc_io::IoStatus::fail(plc_io::IoCode::timeout, "not used");
  }
};

class NullOutput final : public plc_io::RejectOutput {
 public:
  std::string name() const override { return "null"; }
  plc_io::IoStatus open() override { return plc_io::IoStatus::success(); }
  void close() override {}
  plc_io::IoStatus pulse(plc_io::TimeNs, plc_io::TimeNs) override { return plc_io::IoStatus::success(); }
};

struct HandFedLoop {
  HandFedCamera camera;
  plc_io::ConfiguredSpeedBelt belt{100.0};
  NullOutput reject;
  plc_io::VirtualClock clock;
  cell::line::CellLoop loop;

  static cell::line::CellLoop make(HandFedLoop& r) {
    const recipes::RecipeLibrary library(std::string(CELL_SOURCE_DIR) + "/recipes/products");
    auto recipe = library.load_by_name("gear20");
    REQUIRE(recipe.has_value());
    cell::line::LoopConfig config;
    config.frame_timeout = 300'000'000;
    return {{r.camera, r.belt, r.reject, r.clock, nullptr}, cell::line::Inspector(recipe.value(), config.frame), config,
            [](const cell::line::PartEvent&) {}};
  }
  HandFedLoop() : loop(make(*this)) {}
};

}  // namespace

TEST_CASE("sha256_hex matches the FIPS 180-2 test vectors") {
  CHECK(sha256_hex("abc") == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  CHECK(sha256_hex("") == "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
}

TEST_CASE("a token grants its role only with the salt it was hashed with") {
  TokenConfig t;
  t.salt = "pepper";
  t.operator_sha256 = token_hash("pepper", "op");
  t.maintenance_sha256 = token_hash("pepper", "mt");
  CHECK(role_of(t, "op") == Role::operator_role);
  CHECK(role_of(t, "mt") == Role::maintenance);
  CHECK_FALSE(role_of(t, "OP").has_value());
  CHECK_FALSE(role_of(t, "").has_value());
  t.salt = "salt";
  CHECK_FALSE(role_of(t, "op").has_value());
  CHECK_FALSE(role_of(TokenConfig{}, "op").has_value());  // no tokens configured: nobody may change
}

TEST_CASE("the records view counts by shift, recipe and reason, searches, and lists the changes, from the records' own store") {
  const auto dir = fresh_dir("view");
  const auto db = dir / "records.db";
  const std::int64_t t0 = 1'700'000'000'000'000'000;  // ns
  {
    EventStore store(db, EventStore::Access::cell);
    std::vector<StoreEntry> batch;
    // Three parts by hand: two gears in the morning shift (one a defect), a can in the next.
    const std::pair<const char*, cell::line::Reason> parts[] = {
        {"gear20", cell::line::Reason::none}, {"gear20", cell::line::Reason::defect}, {"can330", cell::line::Reason::size}};
    for (std::size_t i = 0; i < 3; ++i) {
      PartRecord r;
      r.seq = store.next_seq() + i;
      r.time_ns = t0 + static_cast<std::int64_t>(i) * 1'000'000'000;
      r.shift = i < 2 ? "2023-11-14 06:00" : "2023-11-14 14:00";
      r.recipe = parts[i].first;
      r.event.sequence = i + 1;
      r.event.verdict = {parts[i].second == cell::line::Reason::none, parts[i].second};
      r.event.score = 0.5 + 0.1 * static_cast<double>(i);
      if (i == 1) r.picture = (dir / "r-2.jpg").string();
      batch.emplace_back(r);
    }
    batch.emplace_back(CellEvent{0, t0 + 5'000'000'000, 0, "recipe_change", "web operator (127.0.0.1)", "gear20 -> can330", "can330", ""});
    batch.emplace_back(CellEvent{0, t0 + 6'000'000'000, 0, kRefusedChange, "unknown (127.0.0.1)", "counter reset: refused", "can330", ""});
    store.write(batch);
  }
  std::ofstream(dir / "r-2.jpg", std::ios::binary) << "JPEG";
  const RecordsView view(db, dir);
  const auto by_recipe = view.counters(Grouping::recipe, {});
  REQUIRE(by_recipe.size() == 2);
  CHECK(by_recipe[1].key == "gear20");
  CHECK(by_recipe[1].parts == 2);
  CHECK(by_recipe[1].rejected == 1);
  const auto by_shift = view.counters(Grouping::shift, {});
  REQUIRE(by_shift.size() == 2);
  CHECK(by_shift[0].key == "2023-11-14 06:00");
  CHECK(by_shift[0].parts == 2);
  // A range of the first two seconds holds the gears only.
  const auto early = view.counters(Grouping::reason, {1.7e9, 1.7e9 + 2});
  std::uint64_t n = 0;
  for (const auto& r : early) n += r.parts;
  CHECK(n == 2);
  // Buckets of 2 s from t0 (a multiple of 2 s): the two gears, then the can; each bucket names its recipes.
  const auto rate = view.reject_rate({}, 2.0);
  REQUIRE(rate.size() == 2);
  CHECK(rate[0].start_unix_s == 1.7e9);
  CHECK(rate[0].parts == 2);
  CHECK(rate[0].rejected == 1);
  CHECK(rate[0].recipes == std::vector<std::string>{"gear20"});
  CHECK(rate[1].start_unix_s == 1.7e9 + 2);
  CHECK(rate[1].rejected == 1);
  CHECK(rate[1].recipes == std::vector<std::string>{"can330"});
  const auto one = view.reject_rate({}, 10.0);  // one bucket across the switch
  REQUIRE(one.size() == 1);
  CHECK(one[0].parts == 3);
  CHECK(one[0].recipes == std::vector<std::string>{"gear20", "can330"});
  EventSearch q;
  q.reason = "defect";
  const auto found = view.search(q);
  REQUIRE(found.size() == 1);
  CHECK(found[0].recipe == "gear20");
  CHECK(found[0].picture);
  REQUIRE(view.picture(found[0].seq).has_value());
  CHECK(view.picture(found[0].seq)->size() == 4);
  CHECK_FALSE(view.picture(found[0].seq + 1).has_value());  // the size reject has none
  const auto changes = view.changes(10);
  REQUIRE(changes.size() == 2);
  CHECK(changes[0].what == kRefusedChange);  // newest first
  CHECK_FALSE(changes[0].done);
  CHECK(changes[1].who == "web operator (127.0.0.1)");
  CHECK(changes[1].done);
  // A shift's name back to its local start.
  const auto start = shift_start_unix_s("2023-11-14 06:00");
  REQUIRE(start.has_value());
  CHECK(shift_of(static_cast<std::int64_t>(*start * 1e9), {6 * 60, 14 * 60, 22 * 60}) == "2023-11-14 06:00");
  CHECK_FALSE(shift_start_unix_s("06:00").has_value());
}

TEST_CASE("/metrics writes cumulative histogram buckets in seconds, with +Inf equal to the count") {
  LiveStatus s;
  s.cell = "c\"1";
  s.inspection_ms = Histogram({1, 10});
  for (double v : {0.5, 0.7, 5.0, 50.0}) s.inspection_ms.add(v);
  s.counters.parts = 4;
  s.counters.rejected = 1;
  s.counters.rejected_by_reason[static_cast<std::size_t>(cell::line::Reason::defect)] = 1;
  s.faults.push_back({"reject_confirm", 2, "t", "w", 1});
  s.fault_table.set(plc_io::FaultCode::reject_confirm, true, 2);
  s.fault_table.set(plc_io::FaultCode::head, false, 5);
  s.head.state = plc_io::HeadStateCode::returning;
  const std::string m = prometheus_text(&s, PublisherState{true, 3, 7});
  CHECK(m.find("cell_inspection_seconds_bucket{le=\"0.001\"} 2\n") != std::string::npos);
  CHECK(m.find("cell_inspection_seconds_bucket{le=\"0.01\"} 3\n") != std::string::npos);
  CHECK(m.find("cell_inspection_seconds_bucket{le=\"+Inf\"} 4\n") != std::string::npos);
  CHECK(m.find("cell_inspection_seconds_count 4\n") != std::string::npos);
  CHECK(m.find("cell_rejected_total{reason=\"defect\"} 1\n") != std::string::npos);
  CHECK(m.find("cell_reject_ratio 0.25\n") != std::string::npos);
  CHECK(m.find("cell_fault_active{fault=\"reject_confirm\",code=\"2\"} 1\n") != std::string::npos);
  CHECK(m.find("cell_fault_active{fault=\"camera\",code=\"4\"} 0\n") != std::string::npos);
  CHECK(m.find("cell_fault_active{fault=\"head\",code=\"9\"} 0\n") != std::string::npos);
  CHECK(m.find("cell_fault_occurrences_total{fault=\"reject_confirm\",code=\"2\"} 2\n") != std::string::npos);
  CHECK(m.find("cell_fault_occurrences_total{fault=\"head\",code=\"9\"} 5\n") != std::string::npos);
  CHECK(m.find("cell_head_state 3\n") != std::string::npos);
  CHECK(m.find("cell_info{cell=\"c\\\"1\",recipe=\"\"} 1\n") != std::string::npos);
  CHECK(m.find("cell_mqtt_queued 3\n") != std::string::npos);
  // Every sample's family is declared before it.
  CHECK(m.find("# TYPE cell_parts_total counter\ncell_parts_total 4\n") != std::string::npos);
}

namespace {

// A row "| priority | code | what: ... |" of the register map's fault table: its code, or -1.
// Parsed by hand: std::regex trips GCC 12's maybe-uninitialized warning in the sanitizer build.
int fault_row_code(const std::string& line) {
  std::vector<std::string> cells;
  std::stringstream in(line);
  for (std::string cell; std::getline(in, cell, '|');) cells.push_back(cell);
  const auto number = [](const std::string& cell) {
    const auto first = cell.find_first_not_of(' '), last = cell.find_last_not_of(' ');
    if (first == std::string::npos) return -1;
    const std::string digits = cell.substr(first, last - first + 1);
    if (digits.find_first_not_of("0123456789") != std::string::npos) return -1;
    return std::stoi(digits);
  };
  if (cells.size() < 4 || !cells[0].empty() || number(cells[1]) < 0 || cells[3].find(':') == std::string::npos) return -1;
  return number(cells[2]);
}

}  // namespace

TEST_CASE("the banner knows every fault code of the PLC's fault table, as the register map's document lists them") {
  // The document's fault table: rows "| priority | code | what: ... |" under its header.
  std::ifstream doc(std::string(CELL_SOURCE_DIR) + "/docs/modbus-register-map.md");
  REQUIRE(doc.good());
  std::set<int> documented;
  bool in_table = false;
  for (std::string line; std::getline(doc, line);) {
    if (line.rfind("| Priority | Code | Fault |", 0) == 0) in_table = true;
    else if (in_table && line.empty()) break;
    if (const int code = in_table ? fault_row_code(line) : -1; code >= 0) documented.insert(code);
  }
  std::set<int> shown;
  std::set<std::string> names;
  for (const FaultText& t : fault_texts()) {
    shown.insert(static_cast<int>(t.code));
    names.insert(t.name);
    CHECK(std::string(t.title).size() > 3);
    CHECK(std::string(t.what_to_do).size() > 20);
    CHECK(&fault_text(t.code) == &t);
  }
  CHECK(documented.size() == plc_io::fault_code_count);
  CHECK(shown == documented);
  CHECK(names.size() == shown.size());  // /metrics' labels tell the codes apart
  CHECK(std::string(fault_text(plc_io::FaultCode::head).name) == "head");
}

TEST_CASE("the cell's fault table: the loop's faults, the records' and the head's, each under its code") {
  using plc_io::FaultCode;
  cell::line::LoopFaults f;
  f.loop_behind = true;  // a frame processed late: code 5, like frames lost
  cell::line::Counters total;
  total.frames_late = 2;
  total.frames_dropped = 1;
  total.belt_faults = 4;
  FaultSources more;
  more.records_fault = true;
  more.records_faults = 3;
  more.head.present = true;
  more.head.state = cell::tracking::HeadState::following;
  more.head.fault = true;  // not answering: input 82 shows 4 whatever it was doing
  more.head.faults = 1;
  const plc_io::FaultTable t = cell_faults(f, total, more);
  CHECK(t.is_active(FaultCode::frames_dropped));
  CHECK(t.occurrences(FaultCode::frames_dropped) == 3);
  CHECK_FALSE(t.is_active(FaultCode::belt));
  CHECK(t.occurrences(FaultCode::belt) == 4);
  CHECK(t.is_active(FaultCode::record));
  CHECK(t.occurrences(FaultCode::record) == 3);
  CHECK(t.is_active(FaultCode::head));
  CHECK(t.occurrences(FaultCode::head) == 1);
  CHECK_FALSE(t.is_active(FaultCode::plc_watchdog));  // the map's own
  CHECK(t.bits() == ((1u << 4) | (1u << 7) | (1u << 8)));
  CHECK(head_published(more.head).state == plc_io::HeadStateCode::fault);
  more.head.fault = false;
  CHECK(head_published(more.head).state == plc_io::HeadStateCode::following);
  CHECK(std::string(to_string(head_published(more.head).state)) == "following");
  CHECK(head_published(cell::line::HeadSnapshot{}).state == plc_io::HeadStateCode::none);
}

TEST_CASE("the live status's banner shows the camera's and the head's faults by their PLC codes, and the head's state") {
  HandFedLoop r;
  LiveFeed feed(LiveFeedConfig{"c1", std::chrono::milliseconds(0), std::chrono::milliseconds(0)});
  FaultSources more;
  more.head.present = true;
  more.head.state = cell::tracking::HeadState::following;
  more.head.followed_seq = 7;
  r.clock.sleep_until(plc_io::ns_from_ms(10));
  r.loop.handle(plc_io::IoStatus::success(), {cv::Mat(480, 640, CV_8UC1, cv::Scalar(45)), 0, 1}, r.clock.now());
  feed.on_cycle(r.loop, r.loop.counters(), "gear20", 1, nullptr, more, true);
  auto s = feed.status();
  REQUIRE(s != nullptr);
  CHECK(s->faults.empty());
  CHECK(s->camera_ok);
  CHECK(s->head.state == plc_io::HeadStateCode::following);
  CHECK(s->head.followed_sequence == 7);
  // The camera falls silent past its watchdog; the head stops answering.
  r.clock.sleep_until(plc_io::ns_from_ms(500));
  r.loop.handle(plc_io::IoStatus::fail(plc_io::IoCode::timeout, "no frame"), {}, plc_io::ns_from_ms(400));
  more.head.fault = true;
  more.head.faults = 1;
  feed.on_cycle(r.loop, r.loop.counters(), "gear20", 1, nullptr, more, true);
  s = feed.status();
  REQUIRE(s->faults.size() == 2);
  std::set<std::pair<std::string, int>> shown;
  for (const FaultNotice& f : s->faults) {
    shown.insert({f.code, f.plc_code});
    CHECK(f.what_to_do == fault_text(static_cast<plc_io::FaultCode>(f.plc_code)).what_to_do);
  }
  CHECK(shown == std::set<std::pair<std::string, int>>{{"camera", 4}, {"head", 9}});
  CHECK_FALSE(s->camera_ok);
  CHECK(s->head.state == plc_io::HeadStateCode::fault);
  CHECK(s->fault_table.occurrences(plc_io::FaultCode::head) == 1);
  const std::string m = prometheus_text(s.get(), std::nullopt);
  CHECK(m.find("cell_fault_active{fault=\"head\",code=\"9\"} 1\n") != std::string::npos);
  CHECK(m.find("cell_head_state 4\n") != std::string::npos);
  // The head answers again: its fault leaves the banner, the camera's stays.
  more.head.fault = false;
  feed.on_cycle(r.loop, r.loop.counters(), "gear20", 1, nullptr, more, true);
  s = feed.status();
  REQUIRE(s->faults.size() == 1);
  CHECK(s->faults[0].code == "camera");
  CHECK(s->head.state == plc_io::HeadStateCode::following);
}

TEST_CASE("the durable queue keeps what was not acknowledged, in order, across a reopen") {
  const auto dir = fresh_dir("queue");
  {
    DurableQueue q(dir, 1 << 20);
    std::vector<QueuedMessage> m{{0, "a/verdict", "1", false}, {0, "a/verdict", "2", false}, {0, "a/counters", "3", true}};
    q.append(m);
    CHECK(q.size() == 3);
    CHECK(q.front().seq == 1);
    q.pop_front();
    q.sync_ack();
  }
  {
    DurableQueue q(dir, 1 << 20);
    REQUIRE(q.size() == 2);
    CHECK(q.front().payload == "2");
    q.pop_front();
    CHECK(q.front().payload == "3");
    CHECK(q.front().retain);
    CHECK(q.next_seq() == 4);
  }
  // Not synced: the second pop was lost with the process, so "2" comes again (at least once).
  DurableQueue q(dir, 1 << 20);
  CHECK(q.front().payload == "2");
}

TEST_CASE("a record cut short by a crash is dropped, and the queue goes on after it") {
  const auto dir = fresh_dir("torn");
  {
    DurableQueue q(dir, 1 << 20);
    std::vector<QueuedMessage> m{{0, "t", "whole", false}, {0, "t", "torn", false}};
    q.append(m);
  }
  const auto size = std::filesystem::file_size(dir / "queue.log");
  std::filesystem::resize_file(dir / "queue.log", size - 3);
  DurableQueue q(dir, 1 << 20);
  REQUIRE(q.size() == 1);
  CHECK(q.front().payload == "whole");
  std::vector<QueuedMessage> more{{0, "t", "next", false}};
  q.append(more);
  CHECK(more[0].seq == 2);  // the torn record's number is given again: it never reached anyone
  DurableQueue again(dir, 1 << 20);
  CHECK(again.size() == 2);
}

TEST_CASE("a full queue drops its oldest messages and counts them") {
  DurableQueue q(fresh_dir("full"), 30);
  std::vector<QueuedMessage> m;
  for (int i = 0; i < 10; ++i) m.push_back({0, "t", "0123456789", false});
  q.append(m);
  CHECK(q.size() == 2);
  CHECK(q.dropped() == 8);
  CHECK(q.front().seq == 9);
}

TEST_CASE("work posted to the loop is withdrawn when the loop does not take it in time") {
  BasicMailbox<int> box;
  int target = 0;
  std::atomic<bool> ran{false};
  const auto r = box.post([&](int&) { ran = true; return std::string("done"); }, std::chrono::milliseconds(50));
  CHECK_FALSE(r.has_value());
  // Serviced afterwards: the withdrawn work never runs.
  box.service(target);
  CHECK_FALSE(ran.load());
}

TEST_CASE("work posted to the loop runs on the servicing thread and its reply comes back") {
  BasicMailbox<int> box;
  int target = 0;
  std::atomic<bool> stop{false};
  std::thread loop([&] {
    while (!stop) {
      box.service(target);
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  });
  const auto id = std::this_thread::get_id();
  const auto r = box.post([id](int&) { return std::string(std::this_thread::get_id() == id ? "same" : "other"); },
                          std::chrono::milliseconds(5000));
  const auto thrown = box.post([](int&) -> std::string { throw std::runtime_error("boom"); },
                               std::chrono::milliseconds(5000));
  stop = true;
  loop.join();
  CHECK(r == "other");
  CHECK(thrown == "error: boom");
}

TEST_CASE("the live frame is drawn with a red box round a rejected part and a green one round an accepted part") {
  LiveFrame f;
  f.image = cv::Mat(120, 160, CV_8UC1, cv::Scalar(30));
  cell::line::PartOverlay rejected;
  rejected.box_px = cv::Rect(10, 40, 40, 40);
  rejected.judged = true;
  rejected.verdict = {false, cell::line::Reason::defect};
  cell::line::PartOverlay accepted = rejected;
  accepted.box_px = cv::Rect(100, 40, 40, 40);
  accepted.verdict = {true, cell::line::Reason::none};
  f.parts = {rejected, accepted};
  const auto bytes = render_live_frame(f);
  const cv::Mat img = cv::imdecode(bytes, cv::IMREAD_COLOR);
  REQUIRE(img.size() == f.image.size());
  const cv::Vec3b r = img.at<cv::Vec3b>(60, 10), g = img.at<cv::Vec3b>(60, 100);  // left edges, mid height
  CHECK(r[2] > 150);
  CHECK(r[1] < 110);
  CHECK(g[1] > 150);
  CHECK(g[2] < 110);
}

TEST_CASE("the line file refuses a token hash that is not SHA-256 hex, naming the key") {
  const auto dir = fresh_dir("line");
  std::ofstream(dir / "l.yaml") << "hmi:\n  enabled: true\n  token_salt: s\n  operator_token_sha256: "
                                   "zzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzzz\n";
  const auto r = cell::app::load_line_file(dir / "l.yaml");
  REQUIRE_FALSE(r);
  CHECK(r.error().message().find("hmi.operator_token_sha256") != std::string::npos);
  std::ofstream(dir / "s.yaml") << "hmi:\n  shifts: [\"06:00\", \"25:00\"]\n";
  const auto s = cell::app::load_line_file(dir / "s.yaml");
  REQUIRE_FALSE(s);
  CHECK(s.error().message().find("hmi.shifts") != std::string::npos);
}
