#pragma once
// Malformed and unexpected requests with the exact answer each must get from the cell's server
// (map: input 0..88, holding 0..4 writable, holding 100..188 read-only; unit id 1).
// Shared by the checker's unit test and the loopback conformance test.
#include <string>
#include <vector>

#include "modbus_bytes.hpp"

namespace test_modbus {

enum class Answer { reply, silent, close };

struct Case {
  std::string name;
  std::vector<std::uint8_t> frame;
  Answer answer;
  std::vector<std::uint8_t> reply;  // when answer == reply
};

inline std::vector<Case> conformance_cases() {
  constexpr std::uint8_t u = 1;
  std::vector<Case> c;
  auto ex = [&](std::string name, std::uint16_t tid, std::vector<std::uint8_t> frame, std::uint8_t fc,
                std::uint8_t code, std::uint8_t unit = 1) {
    c.push_back({std::move(name), std::move(frame), Answer::reply, exc(tid, unit, fc, code)});
  };
  // MBAP header
  c.push_back({"protocol id 1 is not Modbus: dropped silently", adu(1, 1, 6, u, {3, 0, 0, 0, 1}), Answer::silent, {}});
  c.push_back({"protocol id 0xFFFF: dropped silently", adu(2, 0xFFFF, 6, u, {4, 0, 0, 0, 1}), Answer::silent, {}});
  c.push_back({"protocol id 0x0100 with a long body: dropped silently", adu(3, 0x0100, 12, u, {16, 0, 0, 0, 2, 4, 0, 1, 0, 2, 0}), Answer::silent, {}});
  c.push_back({"MBAP length 0: framing lost, closed", adu(4, 0, 0, u, {}), Answer::close, {}});
  c.push_back({"MBAP length 1: framing lost, closed", adu(5, 0, 1, u, {}), Answer::close, {}});
  c.push_back({"MBAP length 263 (longer than any request can be): framing lost, closed", adu(6, 0, 263, u, {3}), Answer::close, {}});
  c.push_back({"MBAP length 0xFFFF: framing lost, closed", adu(7, 0, 0xFFFF, u, {3}), Answer::close, {}});
  // PDU shorter or longer than its function needs (byte count mismatch in the MBAP length)
  ex("function 03 with no data", 10, req(10, u, {3}), 3, 3);
  ex("function 03 truncated after the address", 11, req(11, u, {3, 0, 0}), 3, 3);
  ex("function 03 with one byte too many", 12, req(12, u, {3, 0, 0, 0, 1, 0}), 3, 3);
  ex("function 04 truncated quantity", 13, req(13, u, {4, 0, 0, 0}), 4, 3);
  ex("function 06 truncated value", 14, req(14, u, {6, 0, 1, 0}), 6, 3);
  ex("function 06 with extra bytes", 15, req(15, u, {6, 0, 1, 0, 5, 9, 9}), 6, 3);
  ex("function 16 header only", 16, req(16, u, {16, 0, 0, 0, 1}), 16, 3);
  // quantities
  ex("function 04 quantity 0", 20, req(20, u, {4, 0, 0, 0, 0}), 4, 3);
  ex("function 04 quantity 126", 21, req(21, u, {4, 0, 0, 0, 126}), 4, 3);
  ex("function 04 quantity 0xFFFF", 22, req(22, u, {4, 0, 0, 0xFF, 0xFF}), 4, 3);
  ex("function 03 quantity 0", 23, req(23, u, {3, 0, 0, 0, 0}), 3, 3);
  ex("function 03 quantity 126", 24, req(24, u, {3, 0, 100, 0, 126}), 3, 3);
  ex("quantity is checked before address (spec order)", 25, req(25, u, {4, 0xFF, 0xFF, 0, 0}), 4, 3);
  ex("function 16 quantity 0", 26, req(26, u, {16, 0, 0, 0, 0, 0}), 16, 3);
  ex("function 16 quantity 124", 27, req(27, u, {16, 0, 0, 0, 124, 248}), 16, 3);
  {
    // 124 registers with all their 248 bytes: MBAP length 255, over the spec's 254 but complete.
    std::vector<std::uint8_t> f = adu(32, 0, 255, u, {16, 0, 0, 0, 124, 248});
    f.resize(f.size() + 248, 0);
    ex("function 16 quantity 124 with all its data (MBAP length 255)", 32, f, 16, 3);
    std::vector<std::uint8_t> g = adu(33, 0, 262, u, {16, 0, 0, 0, 127, 255});
    g.resize(g.size() + 255, 0);
    ex("function 16 byte count 255 with all its data (MBAP length 262, the longest framed)", 33, g, 16, 3);
    std::vector<std::uint8_t> h = adu(34, 0, 200, u, {3, 0, 0, 0, 1});
    h.resize(6 + 200, 0);
    ex("function 03 padded to MBAP length 200", 34, h, 3, 3);
  }
  ex("function 16 byte count smaller than quantity x 2", 28, req(28, u, {16, 0, 0, 0, 2, 2, 0, 1}), 16, 3);
  ex("function 16 byte count larger than the data sent", 29, req(29, u, {16, 0, 0, 0, 2, 4, 0, 1}), 16, 3);
  ex("function 16 more data than the byte count", 30, req(30, u, {16, 0, 0, 0, 1, 2, 0, 1, 0, 2}), 16, 3);
  ex("function 16 odd byte count", 31, req(31, u, {16, 0, 0, 0, 1, 3, 0, 1, 0}), 16, 3);
  // functions the cell does not serve
  for (int fc_int : {0x00, 0x01, 0x02, 0x05, 0x07, 0x08, 0x0B, 0x0F, 0x11, 0x14, 0x16, 0x18, 0x2B, 0x41, 0x7F}) {
    const auto fc = static_cast<std::uint8_t>(fc_int);
    ex("function " + std::to_string(fc) + " not served", static_cast<std::uint16_t>(40 + fc),
       req(static_cast<std::uint16_t>(40 + fc), u, {fc, 0, 0, 0, 1}), fc, 1);
  }
  ex("function 0x17 read/write multiple (CVE-2022-0367) refused", 200,
     req(200, u, {0x17, 0, 0, 0, 1, 0xFF, 0xFF, 0, 125, 250, 0, 0}), 0x17, 1);
  ex("function 0x83 (an exception code as a request)", 201, req(201, u, {0x83, 0, 0, 0, 1}), 0x83, 1);
  ex("function 0xFF", 202, req(202, u, {0xFF}), 0xFF, 1);
  // addresses
  ex("input register 89 is past the end", 300, req(300, u, {4, 0, 89, 0, 1}), 4, 2);
  ex("input read 83..92 crosses the end", 301, req(301, u, {4, 0, 83, 0, 10}), 4, 2);
  ex("input register 0xFFFF", 302, req(302, u, {4, 0xFF, 0xFF, 0, 1}), 4, 2);
  ex("input read 0xFF90 + 125 wraps past 0xFFFF", 303, req(303, u, {4, 0xFF, 0x90, 0, 125}), 4, 2);
  ex("holding register 5 is in the gap", 304, req(304, u, {3, 0, 5, 0, 1}), 3, 2);
  ex("holding read 0..5 crosses the writable block's end", 305, req(305, u, {3, 0, 0, 0, 6}), 3, 2);
  ex("holding read 99..100 starts in the gap", 306, req(306, u, {3, 0, 99, 0, 2}), 3, 2);
  ex("holding read 183..192 crosses the mirror's end", 307, req(307, u, {3, 0, 183, 0, 10}), 3, 2);
  ex("holding read 0..125 spans both blocks", 308, req(308, u, {3, 0, 0, 0, 125}), 3, 2);
  // writes to read-only areas
  ex("write single to the mirror (read-only)", 400, req(400, u, {6, 0, 100, 0, 1}), 6, 2);
  ex("write single to holding 5", 401, req(401, u, {6, 0, 5, 0, 1}), 6, 2);
  ex("write single to 0xFFFF", 402, req(402, u, {6, 0xFF, 0xFF, 0, 1}), 6, 2);
  ex("write multiple to the mirror", 403, req(403, u, {16, 0, 110, 0, 1, 2, 0, 1}), 16, 2);
  ex("write multiple 3..5 crosses the writable end", 404, req(404, u, {16, 0, 3, 0, 3, 6, 0, 1, 0, 2, 0, 3}), 16, 2);
  // unit ids that are not ours
  ex("unit id 7 is not ours", 500, req(500, 7, {4, 0, 0, 0, 1}), 4, 0x0B, 7);
  ex("unit id 0xFE is not ours", 501, req(501, 0xFE, {3, 0, 0, 0, 1}), 3, 0x0B, 0xFE);
  return c;
}

}  // namespace test_modbus
