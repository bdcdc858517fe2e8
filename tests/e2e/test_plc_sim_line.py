#!/usr/bin/python3
"""The PLC's view of a running cell, through clients nobody here wrote.

Starts `cell run` on the simulated line with its Modbus TCP server, polls the counters and status
with pymodbus while the line runs, reads them again with mbpoll at the end, checks both against the
cell's own JSON table, then resets the counters by the control-bit handshake.
Usage: test_plc_sim_line.py PATH_TO_CELL
"""
import json
import shutil
import subprocess
import sys
import time

from e2e_checks import check, summary

COUNTERS = 30  # input registers 30..53: u32 counters, high word first (docs/modbus-register-map.md)
NAMES = ["total", "accepts", "rejects", "no_match", "low_score", "defect", "size", "not_inspected",
         "rejects_fired"]
BUSY_BIT = 1 << 2
RESET_BIT = 1 << 2



def u32s(regs):
    return [(regs[i] << 16) | regs[i + 1] for i in range(0, len(regs), 2)]


def read_counters(client):
    rr = client.read_input_registers(COUNTERS, 2 * len(NAMES), slave=1)
    return dict(zip(NAMES, u32s(rr.registers)))


def main():
    try:
        from pymodbus.client import ModbusTcpClient
    except ImportError as e:  # scripts/setup.sh installs it: missing is a failure, never a skip
        print("FAIL: pymodbus.client cannot be imported (python3-pymodbus, python3-serial-asyncio): %s" % e)
        return 1
    cell = sys.argv[1]
    proc = subprocess.Popen(
        [cell, "run", "--product", "gear", "--parts", "12", "--speed", "400", "--real-time",
         "--modbus", "0", "--linger-s", "8", "--json"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stderr.readline()
        port = int(line.strip().rsplit(":", 1)[1])
        client = ModbusTcpClient("127.0.0.1", port=port, timeout=2)
        check(client.connect(), "pymodbus connects")
        check(client.read_input_registers(1, 1, slave=1).registers[0] == 0x1234, "test value 0x1234")

        # While the line runs: busy, and the totals only ever grow.
        seen_busy, history = False, []
        while not client.read_input_registers(6, 1, slave=1).registers[0] & BUSY_BIT:
            time.sleep(0.02)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            status = client.read_input_registers(6, 1, slave=1).registers[0]
            history.append(read_counters(client)["total"])
            if status & BUSY_BIT:
                seen_busy = True
            elif seen_busy:
                break
            time.sleep(0.05)
        check(seen_busy, "busy while the line runs")
        check(recipe_changes(client), "recipe changes by handshake while the line runs")
        check(history == sorted(history), "totals never go back while running")
        check(len(set(history)) > 2, "counters seen changing while the line runs")

        final = read_counters(client)
        check(shutil.which("mbpoll") is not None, "mbpoll is installed (scripts/setup.sh installs it)")
        out = subprocess.run(["mbpoll", "-m", "tcp", "-p", str(port), "-t", "3:int", "-B", "-0",
                              "-r", str(COUNTERS), "-c", str(len(NAMES)), "-1", "127.0.0.1"],
                             capture_output=True, text=True, timeout=10).stdout
        values = [int(l.split()[-1]) for l in out.splitlines() if l.startswith("[")]
        check(values == [final[n] for n in NAMES], "mbpoll reads the same counters as pymodbus")

        # Reset by handshake: set the bit, wait for its ack with zeroed counters, clear it.
        client.write_register(0, RESET_BIT, slave=1)
        acked = False
        for _ in range(100):
            if client.read_input_registers(7, 1, slave=1).registers[0] & RESET_BIT:
                acked = True
                break
            time.sleep(0.02)
        check(acked, "reset counters acknowledged")
        check(all(v == 0 for v in read_counters(client).values()), "counters zero after the reset")
        client.write_register(0, 0, slave=1)
        cleared = False
        for _ in range(100):
            if not client.read_input_registers(7, 1, slave=1).registers[0] & RESET_BIT:
                cleared = True
                break
            time.sleep(0.02)
        check(cleared, "ack cleared after the PLC clears the bit")
        client.close()

        out, err = proc.communicate(timeout=60)
        table = json.loads(out)["total"]
        # One line per change, from the one switching path, saying the PLC asked.
        check(err.count("recipe (plc, asked for '99'): refused") == 1 and
              err.count("recipe (plc, asked for '1'): switched") == 1 and "plc: recipe" not in err,
              "each recipe change the PLC asked for is logged once, naming the PLC: " + err[-1500:])
        by = table["rejected_by_reason"]
        expected = {"total": table["parts_seen"], "accepts": table["accepted"], "rejects": table["rejected"],
                    "no_match": by["no_match"], "low_score": by["low_score"], "defect": by["defect"],
                    "size": by["size"], "not_inspected": by["not_inspected"],
                    "rejects_fired": table["rejects_fired"]}
        check(final == expected, f"PLC counters {final} equal the cell's table {expected}")
        check(table["parts_seen"] == 12, "every part judged")
    finally:
        if proc.poll() is None:
            proc.kill()
    watchdog_scenario(cell, ModbusTcpClient)
    return summary()


def change_recipe(client, number):
    """Execute recipe change (control bit 4) for `number`; returns (done, failed, active recipe)."""
    EXECUTE, DONE, FAILED = 1 << 4, 1 << 6, 1 << 7
    client.write_register(1, number, slave=1)  # the recipe number first, then execute
    client.write_register(0, EXECUTE, slave=1)
    result = None
    for _ in range(300):
        status, ack = client.read_input_registers(6, 2, slave=1).registers
        if ack & EXECUTE and status & (DONE | FAILED):
            result = (bool(status & DONE), bool(status & FAILED))
            break
        time.sleep(0.02)
    client.write_register(0, 0, slave=1)
    for _ in range(300):  # the handshake ends when the cell drops its ack
        if not client.read_input_registers(7, 1, slave=1).registers[0] & EXECUTE:
            break
        time.sleep(0.02)
    active = client.read_input_registers(9, 1, slave=1).registers[0]
    return result, active


def recipe_changes(client):
    """A number no recipe has is refused and the running recipe stays; a known one is taken."""
    check(client.read_input_registers(9, 1, slave=1).registers[0] == 2, "gear20 (2) runs at first")
    refused, active = change_recipe(client, 99)
    check(refused == (False, True) and active == 2, f"recipe 99 refused, 2 still active: {refused} {active}")
    done, active = change_recipe(client, 1)
    check(done == (True, False) and active == 1, f"recipe 1 (can330) taken: {done} {active}")
    return done == (True, False)


def watchdog_scenario(cell, ModbusTcpClient):
    """The PLC beats, stops (the cell must fault and reject everything), then beats again."""
    FAULT_BIT = 1 << 5
    proc = subprocess.Popen(
        [cell, "run", "--product", "gear", "--parts", "40", "--speed", "400", "--real-time",
         "--modbus", "0", "--plc-watchdog-ms", "300", "--linger-s", "1", "--json"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = int(proc.stderr.readline().strip().rsplit(":", 1)[1])
        client = ModbusTcpClient("127.0.0.1", port=port, timeout=2)
        client.connect()

        def status():
            return client.read_input_registers(6, 3, slave=1).registers  # status, ack, fault code

        def beat_for(seconds, beat):
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                beat += 1
                client.write_register(2, beat & 0xFFFF, slave=1)
                time.sleep(0.05)
            return beat

        beat = beat_for(1.0, 0)
        st = status()
        check(not st[0] & FAULT_BIT and st[2] == 0, "no fault while the PLC beats")
        time.sleep(1.0)  # the PLC stops beating
        st = status()
        check(st[0] & FAULT_BIT and st[2] == 1, "fault bit and fault code 1 once the heartbeat stops")
        a1 = read_counters(client)
        time.sleep(1.0)
        a2 = read_counters(client)
        check(a2["accepts"] == a1["accepts"] and a2["total"] > a1["total"],
              "in the safe state parts keep coming and none is accepted")
        beat_for(0.6, beat)
        st = status()
        check(not st[0] & FAULT_BIT and st[2] == 0, "fault clears when the heartbeat resumes")
        client.close()
        proc.communicate(timeout=120)
    except Exception as e:  # a lost link or a dead cell: say which, with the cell's own words
        check(False, f"link to the running cell (watchdog): {e!r}; cell exit status {proc.poll()}")
        if proc.poll() is not None:
            print(proc.stderr.read()[-4000:])
    finally:
        if proc.poll() is None:
            proc.kill()


if __name__ == "__main__":
    sys.exit(main())
