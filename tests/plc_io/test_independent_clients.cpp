// Independent clients (pymodbus under /usr/bin/python3, and mbpoll) against the server fed by a
// test driver that plays the cell: their figures must match the cell's own table at the end.
#include <doctest/doctest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <thread>

#include "plc_io/modbus_server.hpp"
#include "simulated_cell.hpp"
#include "support/command.hpp"

using cell_tests::CommandRun;
using cell_tests::run_command;

using namespace plc_io;

namespace {

const char* python = "/usr/bin/python3";

std::map<std::string, std::uint32_t> table_of(const CellSnapshot& s) {
  const auto& c = s.counters;
  return {{"total", c.total}, {"accepts", c.accepts}, {"rejects", c.rejects}, {"no_match", c.no_match},
          {"low_score", c.low_score}, {"defect", c.defect}, {"size", c.size},
          {"not_inspected", c.not_inspected}, {"rejects_fired", c.rejects_fired},
          {"rejects_confirmed", c.rejects_confirmed}, {"confirm_faults", c.confirm_faults}};
}

struct Line {
  SteadyClock clock;
  std::unique_ptr<ModbusServer> server;
  std::unique_ptr<test_modbus::SimulatedCell> cell;
  Line() {
    ModbusServerConfig c;
    c.port = 0;
    server = std::make_unique<ModbusServer>(c, clock);
    REQUIRE(server->start().ok());
    cell = std::make_unique<test_modbus::SimulatedCell>(*server);
  }
};

// The server alone (no cell behind it), on a free loopback port.
struct Served {
  SteadyClock clock;
  std::unique_ptr<ModbusServer> server;
  explicit Served(ModbusServerConfig c = {}) {
    c.port = 0;
    server = std::make_unique<ModbusServer>(c, clock);
    REQUIRE(server->start().ok());
  }
};

// mbpoll prints "[ref]: \tvalue" per value. (Parsed by hand: std::regex trips GCC 12 warnings
// under ASan.)
std::vector<long long> mbpoll_values(const std::string& out) {
  std::vector<long long> v;
  std::istringstream lines(out);
  std::string line;
  while (std::getline(lines, line)) {
    const auto close = line.find("]:");
    if (line.empty() || line[0] != '[' || close == std::string::npos) continue;
    const auto ref = line.substr(1, close - 1);
    if (ref.empty() || ref.find_first_not_of("0123456789") != std::string::npos) continue;
    std::istringstream value(line.substr(close + 2));
    long long x = 0;
    if (value >> x) v.push_back(x);
  }
  return v;
}

struct Mbpoll {
  std::uint16_t port;
  std::string base() const { return "timeout 10 mbpoll -m tcp -a 1 -0 -1 -o 2 -p " + std::to_string(port) + " "; }
  std::vector<long long> read(const std::string& type, int ref, int count) const {
    const auto r = run_command(base() + "-t " + type + " -r " + std::to_string(ref) + " -c " + std::to_string(count) +
                       " 127.0.0.1");
    REQUIRE_MESSAGE(r.status == 0, r.out);
    auto v = mbpoll_values(r.out);
    REQUIRE_MESSAGE(v.size() == static_cast<std::size_t>(count), r.out);
    return v;
  }
  void write(int ref, int value) const {
    const auto r = run_command(base() + "-t 4 -r " + std::to_string(ref) + " 127.0.0.1 " + std::to_string(value));
    REQUIRE_MESSAGE(r.status == 0, r.out);
  }
  // Polls input register `ref` until (value & mask) == want, at most ~3 s.
  long long wait(int ref, int mask, int want) const {
    for (int i = 0; i < 150; ++i) {
      const auto v = read("3", ref, 1)[0];
      if ((v & mask) == want) return v;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    FAIL("mbpoll: register " << ref << " never reached " << want << " under mask " << mask);
    return -1;
  }
};

// scripts/setup.sh installs both peers: a missing one is a failure, never a skip.
void require_pymodbus() {
  const auto r = run_command(std::string(python) + " -c 'import pymodbus.client'");
  REQUIRE_MESSAGE(r.status == 0, "pymodbus.client is not importable by /usr/bin/python3 (scripts/setup.sh "
                                 "installs python3-pymodbus and python3-serial-asyncio): " << r.out);
}

void require_mbpoll() {
  REQUIRE_MESSAGE(run_command("command -v mbpoll >/dev/null").status == 0,
                  "mbpoll is not installed (scripts/setup.sh installs it)");
}

}  // namespace

TEST_CASE("pymodbus polls, changes recipe and resets counters by handshake, and matches the cell's table") {
  require_pymodbus();
  Line line;
  const std::string script = std::string(CELL_SOURCE_DIR) + "/tests/plc_io/pymodbus_plc.py";
  const auto r = run_command("timeout 60 " + std::string(python) + " " + script + " " + std::to_string(line.server->port()));
  REQUIRE_MESSAGE(r.status == 0, r.out);
  const auto last = r.out.substr(r.out.rfind('{'));
  const auto j = nlohmann::json::parse(last);
  line.cell->stop();
  const auto table = line.cell->table();
  CHECK(table.counters.total > 0);
  for (const auto& [name, value] : table_of(table)) {
    CAPTURE(name);
    CHECK(j.at(name).get<std::uint32_t>() == value);
  }
  CHECK(j.at("recipe").get<int>() == 7);
  CHECK(table.active_recipe == 7);
  CHECK(line.cell->resets() == 1);
  CHECK(line.cell->recipe_requests() == std::vector<std::uint16_t>{7, 500});
}

TEST_CASE("mbpoll reads the test values, runs the handshakes, and its counters match the cell's table") {
  require_mbpoll();
  Line line;
  const Mbpoll mb{line.server->port()};
  const auto t = mb.read("3", 0, 2);
  CHECK(t == std::vector<long long>{reg::map_version_value, 0x1234});
  CHECK(mb.read("3:int -B", 2, 1)[0] == 0x12345678);  // -B: high word first, our default
  CHECK(mb.read("3:int", 2, 1)[0] == 0x56781234);     // mbpoll's own default is low word first
  CHECK(mb.read("4", 101, 1)[0] == 0x1234);           // the holding mirror
  mb.write(0, 1);                                      // online request
  mb.wait(7, 1, 1);
  mb.wait(6, 2, 2);
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  mb.write(1, 5);
  mb.write(0, 1 | 16);  // execute recipe change
  mb.wait(7, 16, 16);
  CHECK(mb.read("3", 9, 1)[0] == 5);
  CHECK((mb.read("3", 6, 1)[0] & 64) == 64);  // recipe change done
  mb.write(0, 1);
  mb.wait(7, 16, 0);
  const auto before = mb.read("3:int -B", 30, 1)[0];
  mb.write(0, 1 | 4);  // reset counters
  mb.wait(7, 4, 4);
  mb.write(0, 1);
  mb.wait(7, 4, 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  mb.write(0, 0);  // offline: the line stops
  mb.wait(7, 1, 0);
  mb.wait(6, 2, 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  const auto counts = mb.read("3:int -B", 30, 11);
  line.cell->stop();
  const auto table = line.cell->table();
  const auto& c = table.counters;
  CHECK(c.total > 0);
  CHECK(static_cast<long long>(c.total) < before + 1000);
  const std::vector<long long> mine = {c.total, c.accepts, c.rejects, c.no_match, c.low_score, c.defect,
                                       c.size, c.not_inspected, c.rejects_fired, c.rejects_confirmed,
                                       c.confirm_faults};
  CHECK(counts == mine);
  CHECK(line.cell->resets() == 1);
  CHECK(table.active_recipe == 5);
}

TEST_CASE("with the word order swapped in config, mbpoll's default (low word first) reads the test values") {
  require_mbpoll();
  ModbusServerConfig c;
  c.map.word_order = WordOrder::low_first;
  Served s(c);
  const Mbpoll mb{s.server->port()};
  CHECK(mb.read("3:int", 2, 1)[0] == 0x12345678);
  const auto r = run_command(mb.base() + "-t 3:float -r 4 -c 1 127.0.0.1");
  CHECK(r.out.find("1234.5") != std::string::npos);
}

TEST_CASE("pymodbus: torn and non-finite belt speeds are refused, one write of control and recipe is one change") {
  require_pymodbus();
  Served s;
  ModbusServer& server = *s.server;
  const std::string script = std::string(CELL_SOURCE_DIR) + "/tests/plc_io/pymodbus_writes.py";
  const auto r = run_command("timeout 30 " + std::string(python) + " " + script + " " + std::to_string(server.port()));
  REQUIRE_MESSAGE(r.status == 0, r.out);
  const auto j = nlohmann::json::parse(r.out.substr(r.out.rfind('{')));
  CHECK(j.at("refused").get<int>() == j.at("tried_bad").get<int>());
  const auto cmd = server.take_commands();
  REQUIRE(cmd.recipe_change.has_value());
  CHECK(*cmd.recipe_change == 9);
  CHECK(cmd.belt_speed_mm_s.value() == 512.5f);
}

TEST_CASE("mbpoll: a float written as one function 16 is taken; NaN and a single register are refused") {
  require_mbpoll();
  Served s;
  ModbusServer& server = *s.server;
  const Mbpoll mb{server.port()};
  const auto nan = run_command(mb.base() + "-t 4:float -B -r 3 127.0.0.1 nan");
  CHECK_MESSAGE(nan.status != 0, nan.out);
  const auto half = run_command(mb.base() + "-t 4 -r 3 127.0.0.1 17402");  // one register: function 06
  CHECK_MESSAGE(half.status != 0, half.out);
  CHECK_FALSE(server.take_commands().belt_speed_mm_s.has_value());
  const auto ok = run_command(mb.base() + "-t 4:float -B -r 3 127.0.0.1 321.5");
  REQUIRE_MESSAGE(ok.status == 0, ok.out);
  CHECK(server.take_commands().belt_speed_mm_s.value() == 321.5f);
  CHECK(mb.read("3:int -B", reg::count_writes_refused, 1)[0] == 2);
}
