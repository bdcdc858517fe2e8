#!/usr/bin/python3
"""The service's watchdog against a fake notify socket (systemd's side, played by this test).

The cell runs as systemd would start it (NOTIFY_SOCKET, WATCHDOG_USEC) on the simulated line in
real time, with its HMI. The test checks READY=1, then WATCHDOG=1 pings from the frame loop; then
the loop is made to hang (`cell run --hang-after-s`): the pings stop while the HMI still answers
(so the pings are the loop's, not any thread's), and, as systemd does once WatchdogSec passes
without a ping, the test kills the cell with SIGABRT and starts it again: READY=1 comes again.
Usage: test_watchdog.py CELL SOURCE_DIR"""
import os
import re
import resource
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request

WATCHDOG_S = 1.0


def fail(why):
    print("FAIL: " + why, flush=True)
    sys.exit(1)


def start(cell, line, sock_path, hang_after_s):
    env = dict(os.environ, NOTIFY_SOCKET=sock_path, WATCHDOG_USEC=str(int(WATCHDOG_S * 1e6)))
    env.pop("WATCHDOG_PID", None)
    proc = subprocess.Popen([cell, "run", "--line", line, "--hang-after-s", str(hang_after_s)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_CORE, (0, 0)))  # SIGABRT: no core
    # Its stderr is read all along: a full pipe would stall the cell for a reason of ours.
    proc.lines = []
    threading.Thread(target=lambda: proc.lines.extend(iter(proc.stderr.readline, "")), daemon=True).start()
    return proc


def messages(sock, until):
    """Every notify datagram until `until` (monotonic), with its arrival time."""
    out = []
    while time.monotonic() < until:
        sock.settimeout(max(0.01, until - time.monotonic()))
        try:
            data = sock.recv(4096).decode()
        except socket.timeout:
            break
        out.append((time.monotonic(), data))
    return out


def wait_ready(sock, within_s):
    end = time.monotonic() + within_s
    while time.monotonic() < end:
        for _, m in messages(sock, min(end, time.monotonic() + 0.5)):
            if "READY=1" in m.split("\n"):
                return True
    return False


def hmi_port(proc, within_s):
    end = time.monotonic() + within_s
    while time.monotonic() < end:
        for line in list(proc.lines):
            m = re.search(r"serving on http://[\d.]+:(\d+)/", line)
            if m:
                return int(m.group(1))
        time.sleep(0.1)
    fail("the cell never printed its HMI port: " + "".join(proc.lines[-20:]))


def main():
    cell, source = sys.argv[1], sys.argv[2]
    work = tempfile.mkdtemp(prefix="cell-watchdog-")
    line = os.path.join(work, "line.yaml")
    with open(line, "w") as f:
        f.write(f"""line:
  name: watchdog-test
recipes:
  library: {source}/recipes/products
records:
  db: {work}/records.db
hmi:
  enabled: true
  port: 0
loop:
  clock: wall
sim:
  products: [gear]
  parts: 1000
  speed_mm_s: 100
""")
    sock_path = os.path.join(work, "notify")
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(sock_path)
    checks = 0
    proc = start(cell, line, sock_path, hang_after_s=4.0)
    try:
        port = hmi_port(proc, 60)
        if not wait_ready(sock, 60):
            fail("no READY=1 from the cell")
        checks += 1
        print("ok: READY=1 once the cell serves", flush=True)
        # Before the hang: pings at least every half interval.
        pings = [t for t, m in messages(sock, time.monotonic() + 2.0) if "WATCHDOG=1" in m.split("\n")]
        if len(pings) < 2:
            fail(f"{len(pings)} WATCHDOG=1 pings in 2 s with WatchdogSec {WATCHDOG_S} s (expected 2 or more)")
        checks += 1
        print(f"ok: {len(pings)} pings in 2 s while the loop runs", flush=True)
        # The hang (4 s after the start): the pings stop for good.
        got = messages(sock, time.monotonic() + 4.0)
        last_ping = max([t for t, m in got if "WATCHDOG=1" in m.split("\n")], default=None)
        silent_for = time.monotonic() - (last_ping if last_ping is not None else 0)
        if last_ping is None or silent_for < 2 * WATCHDOG_S:
            fail(f"the pings did not stop after the loop hung (last one {silent_for:.1f} s ago)")
        checks += 1
        print(f"ok: no ping for {silent_for:.1f} s after the loop hung (WatchdogSec {WATCHDOG_S} s)", flush=True)
        # Its other threads still answer: the pings were the loop's own.
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/status", timeout=5) as r:
            if r.status != 200:
                fail(f"the HMI answered {r.status} while the loop hung")
        if proc.poll() is not None:
            fail("the cell exited by itself instead of hanging")
        checks += 1
        print("ok: the HMI still answers while the loop hangs", flush=True)
        # systemd's action: SIGABRT (WatchdogSignal's default), then the restart (Restart=on-failure).
        proc.send_signal(signal.SIGABRT)
        rc = proc.wait(timeout=30)
        if rc == 0:
            fail("the cell killed by SIGABRT exited 0: systemd would not count it as a failure")
        proc = start(cell, line, sock_path, hang_after_s=3600)
        if not wait_ready(sock, 60):
            fail("no READY=1 from the restarted cell")
        pings = [t for t, m in messages(sock, time.monotonic() + 2.0) if "WATCHDOG=1" in m.split("\n")]
        if len(pings) < 2:
            fail("the restarted cell does not ping")
        checks += 1
        print("ok: restarted on the same records, READY=1 and pings again", flush=True)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        sock.close()
        subprocess.run(["rm", "-rf", work], check=False)
    print(f"{checks} passed, 0 failed", flush=True)


main()
