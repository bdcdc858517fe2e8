#!/usr/bin/python3
"""The operator switches a running cell's recipe with `cell recipe switch`, between parts.

Runs the simulated can line (virtual time) twice with the same seed: once untouched, once with
the control channel, switching can330 -> gear20 -> can330 while it runs, with refused switches in
between (an unknown name, an unknown number, a damaged recipe in a copy of the library). Then:
every verdict given before the first switch is the untouched run's verdict; each verdict was
given by exactly the recipe the cell said was active (the event store records it); a refused
switch left the old recipe running and said why.
Usage: test_recipe_switch.py PATH_TO_CELL   (from the source tree: recipes/products is read)
"""
import json
import os
import shutil
import sqlite3
import subprocess
import sys
import tempfile
import time

from e2e_checks import check, summary

PARTS = 120
RUN = ["run", "--product", "can", "--parts", str(PARTS), "--seed", "5"]



def ask(cell, sock, *args):
    r = subprocess.run([cell, "recipe", *args, "--control", sock], capture_output=True, text=True, timeout=30)
    return r.returncode, (r.stdout + r.stderr).strip()


def last_sequence(status):
    return int(status.rsplit("last part sequence", 1)[1])


def wait_for_verdicts(cell, sock, at_least, proc):
    """Polls the cell's status until it has given `at_least` verdicts (bounded)."""
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        rc, status = ask(cell, sock, "active")
        if rc == 0 and last_sequence(status) >= at_least:
            return status
        time.sleep(0.05)
    raise RuntimeError(f"the cell did not reach part {at_least} (exit {proc.poll()})")


def switched_after(reply):
    """'switched: A -> B after part sequence N (...)' -> N"""
    return int(reply.split("after part sequence ", 1)[1].split(" ", 1)[0])


def damaged_library(tmp):
    lib = os.path.join(tmp, "lib")
    shutil.copytree("recipes/products", lib)
    broken = os.path.join(lib, "broken")
    shutil.copytree(os.path.join(lib, "gear20"), broken)
    path = os.path.join(broken, "recipe.yaml")
    text = open(path).read().replace('name: "gear20"', 'name: "broken"').replace("number: 2", "number: 9")
    text = text.replace("min_score: 0.916", "min_score: 1.5")
    assert "1.5" in text and '"broken"' in text, "the damage took"
    open(path, "w").write(text)
    return lib


def switch_while_running(cell, tmp, lib):
    """The run with the control channel; returns the switch points and the run's exit status."""
    sock = os.path.join(tmp, "cell.sock")
    proc = subprocess.Popen([cell, *RUN, "--recipes", lib, "--control", sock, "--db", os.path.join(tmp, "run.db"),
                             "--events", os.path.join(tmp, "switched.jsonl")],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not os.path.exists(sock) and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
        check(os.path.exists(sock) and (os.stat(sock).st_mode & 0o777) == 0o660, "socket is there, mode 0660")
        rc, status = ask(cell, sock, "active")
        check(rc == 0 and status.startswith("active: can330 (1); switches 0"), f"starts on can330: {status}")

        wait_for_verdicts(cell, sock, 5, proc)
        rc, reply = ask(cell, sock, "switch", "gear20")
        check(rc == 0 and reply.startswith("switched: can330 (1) -> gear20 (2) after part sequence "), reply)
        first = switched_after(reply)

        wait_for_verdicts(cell, sock, first + 6, proc)
        for which, why in (("nosuch", "no recipe named 'nosuch'"), ("99", "product number 99"),
                           ("broken", "match.min_score: expected a number in [0, 1], got '1.5'")):
            rc, reply = ask(cell, sock, "switch", which)
            check(rc == 1 and reply.startswith("refused: ") and why in reply and
                  reply.endswith("gear20 (2) stays active"), f"switch {which} refused: {reply}")
        rc, status = ask(cell, sock, "active")
        check(rc == 0 and status.startswith("active: gear20 (2); switches 1;"), f"still gear20: {status}")

        rc, reply = ask(cell, sock, "switch", "1")  # by product number, as the PLC selects
        check(rc == 0 and reply.startswith("switched: gear20 (2) -> can330 (1) after part sequence "), reply)
        second = switched_after(reply)
        rc, status = ask(cell, sock, "active")
        check(rc == 0 and status.startswith("active: can330 (1); switches 2;"), f"back on can330: {status}")
        _, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    check(err.count("recipe (control channel") == 5, "each switch asked is logged: " + err[-2000:])
    check(not os.path.exists(sock), "the socket is removed when the cell stops")
    return first, second, proc.returncode


def main():
    cell = sys.argv[1]
    with tempfile.TemporaryDirectory() as tmp:
        lib = damaged_library(tmp)
        untouched = subprocess.run([cell, *RUN, "--recipes", lib, "--events", os.path.join(tmp, "untouched.jsonl")],
                                   capture_output=True, text=True, timeout=600)
        check(untouched.returncode == 0, "the untouched run judges every can right: " + untouched.stdout[-600:])
        first, second, status = switch_while_running(cell, tmp, lib)
        # Cans judged by the gear recipe are rejected: the run is not perfect, and says so.
        check(status == 3, f"exit status 3 after cans judged by the gear recipe, got {status}")

        def events(name):
            return [json.loads(line) for line in open(os.path.join(tmp, name))]

        def verdict(e):
            return (e["part_id"], e["verdict"], e["reason"], e["score"], e["belt_u_mm"])

        before = [verdict(e) for e in events("switched.jsonl") if e["seq"] <= first]
        reference = [verdict(e) for e in events("untouched.jsonl") if e["seq"] <= first]
        check(len(before) == first and before == reference,
              f"the {first} verdicts given before the switch are the untouched run's")

        db = sqlite3.connect(os.path.join(tmp, "run.db"))
        rows = db.execute("SELECT seq, recipe, verdict FROM parts ORDER BY seq").fetchall()
        expected = ["can330" if s <= first else "gear20" if s <= second else "can330" for s, _, _ in rows]
        check([r for _, r, _ in rows] == expected,
              f"each verdict is recorded under the one recipe active when it was given (switches after {first}, {second})")
        under_gear = [v for s, r, v in rows if r == "gear20"]
        check(len(under_gear) > 0 and all(v == "reject" for v in under_gear), "a can judged by the gear recipe is rejected")
        after = [e for e in events("switched.jsonl") if e["seq"] > second]
        escapes = [e["seq"] for e in after if e["truth"] and not e["truth"]["good"] and e["verdict"] == "accept"]
        check(not escapes, f"no defective can passes after the switch back (escapes: {escapes})")
        # Cans in view across the switch back were tracked under the gear's geometry (a can cut by
        # the image border is placed by the active recipe's size), so a stale track of one may
        # leave unjudged and be rejected as not_inspected: safe, and counted. Every can that comes
        # into view after those few (at most 3 in view) is judged right.
        last_before = max(e["truth"]["index"] for e in events("switched.jsonl") if e["seq"] <= second and e["truth"])
        arriving = [e for e in after if e["truth"] and e["truth"]["index"] > last_before + 3]
        wrong = [e["seq"] for e in arriving if (e["verdict"] == "accept") != e["truth"]["good"]]
        check(len(arriving) > 5 and not wrong, f"back on can330 the arriving cans are judged right (wrong: {wrong})")
    return summary()


if __name__ == "__main__":
    sys.exit(main())
