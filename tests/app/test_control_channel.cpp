// The control channel as a client sees it: one line in, one line out, bounded in size and time,
// clients served one after another, and a socket only the cell's user and group may use. The
// switch itself, through a running loop, is tested end to end (tests/e2e/test_recipe_switch.py).
#include <doctest/doctest.h>

#include <fcntl.h>
#include <sys/inotify.h>
#include <sys/syscall.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstring>
#include <fstream>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "cell/services/control_channel.hpp"
#include "cell/services/recipe_control.hpp"
#include "recipe_fixture.hpp"
#include "short_run.hpp"

using cell::services::ControlConfig;
using cell::services::ControlDecision;
using cell::services::ControlServer;
using cell::services::request_control;
using recipes_test::TempDir;

namespace {

// Answers every request at once with "echo: REQUEST" (no work for the cell).
ControlDecision echo(const std::string& request) {
  ControlDecision d;
  d.immediate = "echo: " + request;
  return d;
}

ControlConfig config_in(const TempDir& dir) {
  ControlConfig c;
  c.socket_path = (dir.path() / "cell.sock").string();
  c.request_timeout_ms = 300;
  c.answer_timeout_ms = 300;
  return c;
}

std::string ask(const ControlConfig& c, const std::string& request) {
  std::string why;
  const auto reply = request_control(c.socket_path, request, 5000, why);
  return reply ? *reply : "no reply: " + why;
}

// A raw client that sends `bytes` (no newline unless given) and reads what comes back.
std::string raw_exchange(const std::string& path, const std::string& bytes) {
  const int fd = socket(AF_UNIX, SOCK_STREAM, 0);
  REQUIRE(fd >= 0);
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::memcpy(a.sun_path, path.c_str(), path.size() + 1);
  REQUIRE(connect(fd, reinterpret_cast<const sockaddr*>(&a), sizeof(a)) == 0);
  if (!bytes.empty()) REQUIRE(send(fd, bytes.data(), bytes.size(), MSG_NOSIGNAL) > 0);
  std::string got;
  char buf[256];
  for (ssize_t n; (n = recv(fd, buf, sizeof(buf), 0)) > 0;) got.append(buf, static_cast<std::size_t>(n));
  close(fd);
  return got;
}

// Every path chmod() or fchmodat() is asked to change in this process, recorded by the two
// definitions below (they take the place of the C library's, then do the system call).
std::mutex chmod_mutex;
std::vector<std::string> chmodded;

int record_chmod(int dirfd, const char* path, mode_t mode) {
  {
    std::lock_guard lock(chmod_mutex);
    chmodded.emplace_back(path);
  }
  return static_cast<int>(syscall(SYS_fchmodat, dirfd, path, mode));
}

}  // namespace

// unshare() as a sandbox without it answers (a container's default seccomp profile), when asked.
std::atomic<bool> refuse_unshare{false};
extern "C" int unshare(int flags) {
  if (refuse_unshare) {
    errno = EPERM;
    return -1;
  }
  return static_cast<int>(syscall(SYS_unshare, flags));
}

extern "C" int chmod(const char* path, mode_t mode) { return record_chmod(AT_FDCWD, path, mode); }
extern "C" int fchmodat(int dirfd, const char* path, mode_t mode, int /*flags*/) {
  return record_chmod(dirfd, path, mode);
}

TEST_CASE("control_socket_is_only_for_the_cells_user_and_group") {
  TempDir dir;
  ControlServer server(config_in(dir), echo);
  REQUIRE(server.start().ok());
  struct stat st {};
  REQUIRE(lstat(config_in(dir).socket_path.c_str(), &st) == 0);
  CHECK(S_ISSOCK(st.st_mode));
  CHECK((st.st_mode & 0777) == cell::services::control_socket_mode);
  server.stop();
  CHECK_FALSE(std::filesystem::exists(config_in(dir).socket_path));
}

// The mode is the socket's from the moment its file appears: created under the umask that gives
// it, never changed by a chmod after bind (recorded above), whatever the process's umask, which
// start() leaves as it was. A watcher also looks at the file as soon as inotify reports it.
TEST_CASE("control_socket_has_its_mode_from_the_moment_it_appears") {
  for (const mode_t process_umask : {mode_t{0}, mode_t{022}, mode_t{077}}) {
    CAPTURE(process_umask);
    TempDir dir;
    const auto cfg = config_in(dir);
    const int in = inotify_init1(IN_CLOEXEC);
    REQUIRE(in >= 0);
    REQUIRE(inotify_add_watch(in, dir.path().c_str(), IN_CREATE) >= 0);
    mode_t first_seen = 0;
    std::thread watcher([&] {
      alignas(inotify_event) char buf[4096];
      if (read(in, buf, sizeof buf) <= 0) return;
      struct stat st {};
      if (lstat(cfg.socket_path.c_str(), &st) == 0) first_seen = st.st_mode;
    });
    const mode_t old = umask(process_umask);
    ControlServer server(cfg, echo);
    {
      std::lock_guard lock(chmod_mutex);
      chmodded.clear();
    }
    const bool started = server.start().ok();
    const mode_t after = umask(old);
    {
      std::lock_guard lock(chmod_mutex);
      CHECK(chmodded.empty());
    }
    watcher.join();
    close(in);
    REQUIRE(started);
    CHECK(after == process_umask);  // the process's umask was not touched
    CHECK(S_ISSOCK(first_seen));
    CHECK((first_seen & 07777) == cell::services::control_socket_mode);
    struct stat st {};
    REQUIRE(lstat(cfg.socket_path.c_str(), &st) == 0);
    CHECK((st.st_mode & 07777) == cell::services::control_socket_mode);
    CHECK(ask(cfg, "hello") == "echo: hello");
  }
}

// Where unshare is refused the socket is bound under the process's umask and given its mode by path
// before it listens: the mode is right by the time any client can connect.
TEST_CASE("control_socket_mode_without_unshare: set before listen, under any umask") {
  for (const mode_t process_umask : {mode_t{0}, mode_t{077}}) {
    CAPTURE(process_umask);
    TempDir dir;
    const auto cfg = config_in(dir);
    const mode_t old = umask(process_umask);
    {
      std::lock_guard lock(chmod_mutex);
      chmodded.clear();
    }
    refuse_unshare = true;
    ControlServer server(cfg, echo);
    const bool started = server.start().ok();
    refuse_unshare = false;
    umask(old);
    REQUIRE(started);
    {
      std::lock_guard lock(chmod_mutex);
      CHECK(chmodded == std::vector<std::string>{cfg.socket_path});
    }
    struct stat st {};
    REQUIRE(lstat(cfg.socket_path.c_str(), &st) == 0);
    CHECK((st.st_mode & 07777) == cell::services::control_socket_mode);
    CHECK(ask(cfg, "hello") == "echo: hello");
  }
}

TEST_CASE("control_clients_are_answered_one_after_another") {
  TempDir dir;
  ControlServer server(config_in(dir), echo);
  REQUIRE(server.start().ok());
  std::vector<std::thread> clients;
  std::vector<std::string> replies(6);
  for (std::size_t i = 0; i < replies.size(); ++i)
    clients.emplace_back([&, i] { replies[i] = ask(config_in(dir), "status " + std::to_string(i)); });
  for (auto& t : clients) t.join();
  for (std::size_t i = 0; i < replies.size(); ++i) CHECK(replies[i] == "echo: status " + std::to_string(i));
}

TEST_CASE("control_refuses_a_request_longer_than_its_limit_and_keeps_serving") {
  TempDir dir;
  ControlServer server(config_in(dir), echo);
  REQUIRE(server.start().ok());
  const std::string reply = raw_exchange(config_in(dir).socket_path, std::string(10000, 'x') + "\n");
  CHECK(reply.rfind("error: request longer than 256 bytes", 0) == 0);
  CHECK(ask(config_in(dir), "status") == "echo: status");
}

TEST_CASE("control_drops_a_client_that_never_finishes_its_line") {
  TempDir dir;
  ControlServer server(config_in(dir), echo);
  REQUIRE(server.start().ok());
  const std::string reply = raw_exchange(config_in(dir).socket_path, "swit");  // and then silence
  CHECK(reply.rfind("error: no complete request line within 300 ms", 0) == 0);
  CHECK(ask(config_in(dir), "status") == "echo: status");
}

TEST_CASE("control_never_sends_a_requests_control_bytes_back_and_keeps_serving") {
  TempDir dir;
  std::atomic<int> handled{0};
  ControlServer server(config_in(dir), [&handled](const std::string& request) {
    ++handled;
    return echo(request);
  });
  REQUIRE(server.start().ok());
  // An ANSI escape (clear screen, retitle the terminal), a bell, a C1 control, a stray NUL.
  for (const std::string& bytes : {std::string("switch \x1b[2J\x1b]0;owned\x07gear\n"), std::string("status\x9b" "2J\n"),
                                  std::string("sta\0tus\n", 8)}) {
    const std::string reply = raw_exchange(config_in(dir).socket_path, bytes);
    CAPTURE(reply);
    CHECK(reply.rfind("error: request byte ", 0) == 0);
    CHECK(std::none_of(reply.begin(), reply.end() - 1, [](char ch) {
      const auto u = static_cast<unsigned char>(ch);
      return u < 0x20 || u > 0x7e;
    }));
  }
  CHECK(raw_exchange(config_in(dir).socket_path, "switch \x1b[2J\n").rfind("error: request byte 8 is 0x1b:", 0) == 0);
  CHECK(handled == 0);  // none reached the handler (nor the cell's log)
  CHECK(raw_exchange(config_in(dir).socket_path, "status\r\n") == "echo: status\n");  // CRLF is a line end
  CHECK(ask(config_in(dir), "status") == "echo: status");
}

TEST_CASE("control_withdraws_work_the_cell_did_not_take_in_time") {
  TempDir dir;
  bool ran = false;
  ControlServer server(config_in(dir), [&](const std::string&) {
    ControlDecision d;
    d.work = [&](cell::line::CellLoop&) {
      ran = true;
      return std::string("done");
    };
    return d;
  });
  REQUIRE(server.start().ok());
  // Nobody calls service(): no frames, so the request is refused, not left to act on later.
  CHECK(ask(config_in(dir), "switch gear20").rfind("refused: the cell did not take the request", 0) == 0);
  CHECK_FALSE(ran);
}

TEST_CASE("control_replaces_a_stale_socket_but_not_a_live_one_or_a_file") {
  TempDir dir;
  const ControlConfig c = config_in(dir);
  {
    ControlServer first(c, echo);
    REQUIRE(first.start().ok());
    ControlServer second(c, echo);
    const auto st = second.start();
    CHECK_FALSE(st.ok());
    CHECK(st.message.find("another cell is listening") != std::string::npos);
  }
  // A socket file left behind by a cell that died.
  const int fd = socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::memcpy(a.sun_path, c.socket_path.c_str(), c.socket_path.size() + 1);
  REQUIRE(bind(fd, reinterpret_cast<const sockaddr*>(&a), sizeof(a)) == 0);
  close(fd);
  {
    ControlServer after_crash(c, echo);
    CHECK(after_crash.start().ok());
    CHECK(ask(c, "status") == "echo: status");
  }
  std::ofstream(c.socket_path) << "not a socket";
  ControlServer on_a_file(c, echo);
  const auto st = on_a_file.start();
  CHECK_FALSE(st.ok());
  CHECK(st.message.find("is not a socket") != std::string::npos);
  CHECK(std::filesystem::exists(c.socket_path));
}

TEST_CASE("control_client_says_when_no_cell_listens") {
  TempDir dir;
  std::string why;
  CHECK_FALSE(request_control((dir.path() / "none.sock").string(), "status", 1000, why).has_value());
  CHECK(why.find("cannot reach the cell") != std::string::npos);
}

TEST_CASE("recipe_switch_is_prepared_from_the_library_by_name_or_number") {
  TempDir lib;
  recipes_test::write_valid_recipe(lib.path(), "alpha", 11);
  const auto broken = recipes_test::write_valid_recipe(lib.path(), "broken", 12);
  recipes_test::replace_in_file(broken / "recipe.yaml", "min_score: 0.8", "min_score: 1.5");
  calibration::BeltFrame frame;
  frame.px_per_mm = 3.0;
  const cell::services::RecipeSwitcher switcher(lib.path(), frame);
  const auto by_name = switcher.prepare("alpha");
  REQUIRE(by_name.inspector.has_value());
  CHECK(by_name.inspector->recipe().number == 11);
  const auto by_number = switcher.prepare("11");
  REQUIRE(by_number.inspector.has_value());
  CHECK(by_number.inspector->recipe().name == "alpha");
  const auto unknown = switcher.prepare("nosuch");
  CHECK_FALSE(unknown.inspector.has_value());
  CHECK(unknown.why.find("no recipe named 'nosuch'") != std::string::npos);
  const auto damaged = switcher.prepare("broken");
  CHECK_FALSE(damaged.inspector.has_value());
  CHECK(damaged.why.find("match.min_score") != std::string::npos);
  CHECK_FALSE(switcher.prepare("99").inspector.has_value());
  CHECK_FALSE(switcher.prepare("../broken").inspector.has_value());
}

TEST_CASE("control_is_served_while_the_cell_lingers_after_its_run") {
  TempDir dir;
  cell::app::SimRunOptions o = short_run("gear", 2, 7);
  o.control_path = (dir.path() / "cell.sock").string();
  o.linger_s = 2.0;
  std::atomic<std::uint64_t> cycles{0};
  o.each_cycle = [&cycles](cell::line::CellLoop&) { ++cycles; };
  std::string reply;
  std::thread client([&] {
    // Wait for the line's last cycle: cycles stop coming (a virtual-time run steps them back to
    // back). A request made while the line still runs is answered by a cycle, so waiting too
    // little cannot fail this test; only an unserved linger can.
    for (std::uint64_t seen = 0; seen == 0 || seen != cycles.load();) {
      seen = cycles.load();
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    std::string why;
    reply = request_control(o.control_path, "status", 5000, why).value_or("no reply: " + why);
  });
  cell::app::run_simulated_line(o, false);
  client.join();
  CHECK(reply.rfind("active: gear20 (2); switches 0; last part sequence 2", 0) == 0);
}
