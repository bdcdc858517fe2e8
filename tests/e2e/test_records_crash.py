#!/usr/bin/python3
"""Nothing published is lost: the simulated line runs with records and an event stream, is killed
with SIGKILL at random moments and restarted on the same database each time. After every kill:

  - every verdict the killed run had published (a complete line of its event stream) is in the
    database exactly once, with the verdict the stream said;
  - no part of any run is recorded twice;
  - the counters (lifetime, per recipe, per shift) equal what the records say;
  - PRAGMA integrity_check is ok.

Now and then maintenance resets the counters while the cell runs (`cell counters --reset`), so
the counts since a reset are checked too. The last run is left to finish.

usage: test_records_crash.py CELL [--kills N] [--seed S] [--keep DIR]
The suite runs a short version (12 kills); CELL_RECORDS_CRASH=long runs the issue's 120 (about
ten minutes on the 2-core machine), as does --kills 120.
"""
import argparse
import json
import os
import random
import shutil
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time

COUNTER_NAMES = ["total", "accepted", "rejected", "rejected.no_match", "rejected.low_score",
                 "rejected.defect", "rejected.size", "rejected.not_inspected", "rejected.missing_hole",
                 "rejects_fired",
                 "rejects_confirmed", "rejects_unconfirmed", "faults"]
REASONS = ["no_match", "low_score", "defect", "size", "not_inspected", "missing_hole"]


def fail(msg):
    print("FAIL: " + msg, flush=True)
    sys.exit(1)


def published_lines(path):
    """The complete lines of an event stream (a kill may cut the last one short)."""
    if not os.path.exists(path):
        return []
    with open(path, "rb") as f:
        data = f.read()
    out = []
    for raw in data.split(b"\n")[:-1]:
        out.append(json.loads(raw))
    return out


def expected_counts(db, where):
    """What the counters should say for the part records (and fault events) selected by `where`."""
    c = {name: 0 for name in COUNTER_NAMES}
    part_where, event_where = where
    q = lambda sql: db.execute(sql).fetchone()[0]
    c["total"] = q(f"SELECT COUNT(*) FROM parts WHERE {part_where}")
    c["accepted"] = q(f"SELECT COUNT(*) FROM parts WHERE verdict = 'accept' AND {part_where}")
    c["rejected"] = q(f"SELECT COUNT(*) FROM parts WHERE verdict = 'reject' AND {part_where}")
    for r in REASONS:
        c["rejected." + r] = q(f"SELECT COUNT(*) FROM parts WHERE verdict = 'reject' AND reason = '{r}' AND {part_where}")
    c["rejects_fired"] = q(f"SELECT COUNT(*) FROM parts WHERE fired_s IS NOT NULL AND fire_ok = 1 AND {part_where}")
    c["rejects_confirmed"] = q(f"SELECT COUNT(*) FROM parts WHERE confirmed = 1 AND {part_where}")
    c["rejects_unconfirmed"] = q(f"SELECT COUNT(*) FROM parts WHERE confirmed = 0 AND {part_where}")
    c["faults"] = q(f"SELECT COUNT(*) FROM events WHERE kind = 'fault' AND {event_where}")
    return c


def stored_counts(db, scope, key):
    c = {name: 0 for name in COUNTER_NAMES}
    for name, value in db.execute("SELECT name, value FROM counters WHERE scope = ? AND key = ?", (scope, key)):
        c[name] = value
    return c


def check_database(path, streams):
    db = sqlite3.connect(path)
    try:
        ok = db.execute("PRAGMA integrity_check").fetchall()
        if ok != [("ok",)]:
            fail(f"integrity_check: {ok}")
        if not db.execute("SELECT COUNT(*) FROM sqlite_master WHERE name = 'parts'").fetchone()[0]:
            # Killed before the first start had made the schema: nothing can have been published.
            if any(published_lines(s) for s in streams):
                fail("verdicts were published before the database had its schema")
            return 0
        # Every published verdict, exactly once.
        for stream in streams:
            for line in published_lines(stream):
                rows = db.execute("SELECT run, batch, loop_seq, verdict, reason FROM parts WHERE seq = ?",
                                  (line["record"],)).fetchall()
                if len(rows) != 1:
                    fail(f"{stream}: published record {line['record']} is in the database {len(rows)} times")
                run, batch, loop_seq, verdict, reason = rows[0]
                if (run, batch, loop_seq, verdict, reason) != (line["run"], line["batch"], line["seq"],
                                                                line["verdict"], line["reason"]):
                    fail(f"{stream}: record {line['record']} is {rows[0]}, the stream published {line}")
        dup = db.execute("SELECT run, batch, loop_seq, COUNT(*) FROM parts GROUP BY run, batch, loop_seq "
                         "HAVING COUNT(*) > 1 LIMIT 1").fetchall()
        if dup:
            fail(f"a part recorded twice: {dup}")
        # The counters equal the records: lifetime, then since the last reset per recipe and shift.
        life = stored_counts(db, "lifetime", "")
        want = expected_counts(db, ("1", "1"))
        if life != want:
            fail(f"lifetime counters {life} but the records say {want}")
        after_seq, reset_ns = db.execute(
            "SELECT COALESCE(MAX(after_seq), 0), COALESCE(MAX(time_ns), 0) FROM resets").fetchone()
        last_reset_id = db.execute("SELECT COALESCE(MAX(id), 0) FROM events WHERE kind = 'counter_reset'").fetchone()[0]
        for scope, column in (("recipe", "recipe"), ("shift", "shift")):
            keys = [k for (k,) in db.execute(f"SELECT DISTINCT {column} FROM parts WHERE seq > ?", (after_seq,))]
            keys += [k for (k,) in db.execute(f"SELECT DISTINCT {column} FROM events WHERE kind = 'fault' AND id > ?",
                                              (last_reset_id,)) if k]
            for key in set(keys):
                have = stored_counts(db, scope, key)
                want = expected_counts(db, (f"seq > {after_seq} AND {column} = '{key}'",
                                            f"id > {last_reset_id} AND {column} = '{key}'"))
                if have != want:
                    fail(f"{scope} {key} counters {have} but the records since the reset say {want}")
            stray = db.execute("SELECT COUNT(*) FROM counters WHERE scope = ? AND key NOT IN "
                               f"(SELECT DISTINCT {column} FROM parts WHERE seq > ? UNION "
                               f"SELECT DISTINCT {column} FROM events WHERE kind = 'fault' AND id > ?)",
                               (scope, after_seq, last_reset_id)).fetchone()[0]
            if stray:
                fail(f"{stray} {scope} counters for no record since the last reset")
        return db.execute("SELECT COUNT(*) FROM parts").fetchone()[0]
    finally:
        db.close()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("cell")
    ap.add_argument("--kills", type=int, default=120 if os.environ.get("CELL_RECORDS_CRASH") == "long" else 12)
    ap.add_argument("--seed", type=int, default=16)
    ap.add_argument("--keep", help="keep the database and streams in this folder")
    a = ap.parse_args()
    rng = random.Random(a.seed)
    work = a.keep or tempfile.mkdtemp(prefix="cell-records-crash-")
    os.makedirs(work, exist_ok=True)
    db = os.path.join(work, "cell.db")
    # Both products, many parts, fast: verdicts and rejects all the time, in virtual time.
    run = [a.cell, "run", "--db", db, "--speed", "400", "--product", "both"]
    streams, published, killed_at, resets = [], 0, [], 0
    started = time.monotonic()
    try:
        for i in range(a.kills + 1):
            stream = os.path.join(work, f"stream-{i:03}.jsonl")
            streams.append(stream)
            last = i == a.kills
            args = run + ["--event-stream", stream, "--parts", "40" if last else "3000"]
            p = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            if last:
                _, err = p.communicate(timeout=600)
                if p.returncode not in (0, 3):
                    fail(f"the last run exited {p.returncode}: {err.decode()[-2000:]}")
            else:
                # Mostly while verdicts flow (from the first one published on), sometimes during
                # the start-up (the schema, the start event, the recipes loading).
                during_startup = rng.random() < 0.1
                if not during_startup:
                    deadline = time.monotonic() + 120
                    while not published_lines(stream) and p.poll() is None and time.monotonic() < deadline:
                        time.sleep(0.02)
                delay = rng.uniform(0.0, 3.0) if during_startup else rng.uniform(0.02, 2.5)
                if rng.random() < 0.3:
                    time.sleep(delay / 2)
                    r = subprocess.run([a.cell, "counters", "--db", db, "--reset", "--why", f"crash test {i}",
                                        "--who", "test"], capture_output=True, timeout=60)
                    resets += r.returncode == 0
                    time.sleep(delay / 2)
                else:
                    time.sleep(delay)
                if p.poll() is not None:
                    fail(f"run {i} ended by itself ({p.returncode}) before its kill: "
                         f"{p.stderr.read().decode()[-2000:]}")
                p.send_signal(signal.SIGKILL)
                p.wait()
                p.stderr.close()
                killed_at.append(delay)
            lines = len(published_lines(stream))
            published += lines
            total = check_database(db, streams)
            when = "finished" if last else f"killed {delay:.2f} s {'into the start' if during_startup else 'after its first verdict'}"
            print(f"run {i}: {when}, {lines} published, "
                  f"{total} records in the database", flush=True)
        print(f"{a.kills} kills, {published} verdicts published, {total} records, {resets} counter resets while "
              f"running, every published verdict recorded once, counters equal to the records, integrity ok "
              f"({time.monotonic() - started:.0f} s)")
        print("1 passed, 0 failed")
    finally:
        if not a.keep:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
