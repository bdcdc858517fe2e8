"""Plays a PLC against the cell's Modbus server with pymodbus (an independent client).

Usage: pymodbus_plc.py PORT. Prints one JSON line with the final counters; exits non-zero with a
message on the first check that fails. Every wait is bounded.
"""
import json
import struct
import sys
import time

from pymodbus.client import ModbusTcpClient

UNIT = 1
IN_COUNT = 89
ONLINE, RESULT_ACK, RESET, CLEAR_FAULT, RECIPE, INHIBIT = (1 << i for i in range(6))
S_READY, S_ONLINE, S_BUSY, S_VALID, S_PASSED, S_FAULT, S_DONE, S_FAILED = (1 << i for i in range(8))
COUNTERS = ["total", "accepts", "rejects", "no_match", "low_score", "defect", "size",
            "not_inspected", "rejects_fired", "rejects_confirmed", "confirm_faults", "results_overrun"]


def fail(why):
    print("FAIL: " + why, file=sys.stderr)
    sys.exit(1)


def u32(regs, a):  # high word first (the map's default)
    return (regs[a] << 16) | regs[a + 1]


def f32(regs, a):
    return struct.unpack(">f", struct.pack(">HH", regs[a], regs[a + 1]))[0]


class Plc:
    def __init__(self, port):
        self.c = ModbusTcpClient("127.0.0.1", port=port, timeout=2)
        if not self.c.connect():
            fail("cannot connect")
        self.control = 0

    def inputs(self):
        r = self.c.read_input_registers(0, IN_COUNT, slave=UNIT)
        if r.isError():
            fail("read input registers: %s" % r)
        return r.registers

    def mirror(self):
        r = self.c.read_holding_registers(100, IN_COUNT, slave=UNIT)
        if r.isError():
            fail("read holding mirror: %s" % r)
        return r.registers

    def set_control(self, bits):
        self.control = bits
        r = self.c.write_register(0, bits, slave=UNIT)
        if r.isError():
            fail("write control: %s" % r)

    def wait(self, what, predicate, timeout_s=3.0):
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            regs = self.inputs()
            if predicate(regs):
                return regs
            time.sleep(0.005)
        fail("timed out waiting for " + what)

    def counters(self, regs):
        return {name: u32(regs, 30 + 2 * i) for i, name in enumerate(COUNTERS)}


def main():
    plc = Plc(int(sys.argv[1]))
    regs = plc.inputs()
    if regs[0] != 3 or regs[1] != 0x1234 or u32(regs, 2) != 0x12345678 or f32(regs, 4) != 1234.5:
        fail("test values wrong: %s" % regs[:6])

    plc.set_control(ONLINE)
    plc.wait("online ack", lambda r: r[7] & ONLINE and r[6] & S_ONLINE)
    plc.wait("parts counted", lambda r: u32(r, 30) >= 50)

    # Polling while the line runs: every read is one consistent snapshot.
    last_total, last_seq = 0, 0
    for _ in range(40):
        for regs in (plc.inputs(), plc.mirror()):
            c = plc.counters(regs)
            if c["total"] != c["accepts"] + c["rejects"]:
                fail("inconsistent snapshot: %s" % c)
            if c["rejects"] != sum(c[k] for k in ("no_match", "low_score", "defect", "size", "not_inspected")):
                fail("rejects by reason do not add up: %s" % c)
            if c["total"] < last_total or u32(regs, 12) < last_seq:
                fail("counters went back")
            last_total, last_seq = c["total"], u32(regs, 12)
        time.sleep(0.01)

    # The result FIFO: each acknowledge shows the next, in sequence order.
    prev = None
    for _ in range(5):
        regs = plc.wait("a result", lambda r: r[6] & S_VALID)
        seq = u32(regs, 14)
        if prev is not None and seq <= prev:
            fail("result sequence did not advance: %d after %d" % (seq, prev))
        prev = seq
        plc.set_control(ONLINE | RESULT_ACK)
        plc.wait("result ack", lambda r: r[7] & RESULT_ACK)
        plc.set_control(ONLINE)
        plc.wait("result ack cleared", lambda r: not r[7] & RESULT_ACK)

    # Recipe change with the handshake, a good one and a refused one.
    plc.c.write_register(1, 7, slave=UNIT)
    plc.set_control(ONLINE | RECIPE)
    regs = plc.wait("recipe ack", lambda r: r[7] & RECIPE)
    if not regs[6] & S_DONE or regs[6] & S_FAILED or regs[9] != 7:
        fail("recipe 7 not active after ack: status %x recipe %d" % (regs[6], regs[9]))
    plc.set_control(ONLINE)
    plc.wait("recipe ack cleared", lambda r: not r[7] & RECIPE)
    plc.c.write_register(1, 500, slave=UNIT)
    plc.set_control(ONLINE | RECIPE)
    regs = plc.wait("recipe ack (refused)", lambda r: r[7] & RECIPE)
    if not regs[6] & S_FAILED or regs[6] & S_DONE or regs[9] != 7:
        fail("recipe 500 should have failed: status %x recipe %d" % (regs[6], regs[9]))
    plc.set_control(ONLINE)
    plc.wait("recipe ack cleared", lambda r: not r[7] & RECIPE)

    # Counter reset: the read that shows the ack shows the reset counters.
    before = plc.counters(plc.inputs())["total"]
    plc.set_control(ONLINE | RESET)
    regs = plc.wait("reset ack", lambda r: r[7] & RESET)
    after = plc.counters(regs)["total"]
    if after >= before or after > 50:
        fail("counters not reset in the acknowledged snapshot: %d -> %d" % (before, after))
    plc.set_control(ONLINE)
    plc.wait("reset ack cleared", lambda r: not r[7] & RESET)
    plc.wait("parts counted again", lambda r: u32(r, 30) >= 30)

    # Stop the line, then read the final table.
    plc.set_control(0)
    plc.wait("offline", lambda r: not r[7] & ONLINE and not r[6] & S_ONLINE)
    time.sleep(0.05)
    final = plc.counters(plc.inputs())
    final["recipe"] = plc.inputs()[9]
    print(json.dumps(final))


if __name__ == "__main__":
    main()
