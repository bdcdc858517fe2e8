"""Writes what a careless or hostile PLC might to the cell's Modbus server, with pymodbus (an
independent client), and checks each answer.

Usage: pymodbus_writes.py PORT. Torn (function 06) and non-finite, zero, negative or too-high belt
speeds must be refused with an exception and change nothing; one function 16 of control + requested
recipe is one change; a valid speed in one function 16 is taken. Prints one JSON line with what the
server reported; exits non-zero with a message on the first check that fails.
"""
import json
import math
import struct
import sys

from pymodbus.client import ModbusTcpClient
from pymodbus.pdu import ExceptionResponse

UNIT = 1
SPEED = 3
RECIPE_BIT = 1 << 4
REFUSED = 80  # count_writes_refused, u32


def fail(why):
    print("FAIL: " + why, file=sys.stderr)
    sys.exit(1)


def words(v):  # f32 as two registers, high word first (the map's default)
    hi, lo = struct.unpack(">HH", struct.pack(">f", v))
    return [hi, lo]


def expect_exception(r, code, what):
    if not isinstance(r, ExceptionResponse) or r.exception_code != code:
        fail("%s: expected exception %d, got %s" % (what, code, r))


def main():
    c = ModbusTcpClient("127.0.0.1", port=int(sys.argv[1]), timeout=2)
    if not c.connect():
        fail("cannot connect")
    good = words(512.5)
    expect_exception(c.write_register(SPEED, good[0], slave=UNIT), 2, "function 06 to the speed's high word")
    expect_exception(c.write_register(SPEED + 1, good[1], slave=UNIT), 2, "function 06 to the speed's low word")
    bad = [math.nan, math.inf, -math.inf, 0.0, -12.0, 1.0e6]
    for v in bad:
        expect_exception(c.write_registers(SPEED, words(v), slave=UNIT), 3, "belt speed %r" % v)
    held = c.read_holding_registers(SPEED, 2, slave=UNIT)
    if held.isError() or held.registers != [0, 0]:
        fail("refused writes changed the speed registers: %s" % held)
    r = c.write_registers(0, [RECIPE_BIT, 9], slave=UNIT)  # one request: control + recipe
    if r.isError():
        fail("control + recipe in one write: %s" % r)
    r = c.write_registers(SPEED, good, slave=UNIT)
    if r.isError():
        fail("valid belt speed: %s" % r)
    counts = c.read_input_registers(REFUSED, 2, slave=UNIT)
    if counts.isError():
        fail("read refused count: %s" % counts)
    print(json.dumps({"refused": (counts.registers[0] << 16) | counts.registers[1], "tried_bad": 2 + len(bad)}))
    c.close()


if __name__ == "__main__":
    main()
