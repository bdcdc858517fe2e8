"""Counted checks for the end-to-end scripts: a failed check prints what failed and the run goes
on, so one run reports every failure; `summary()` prints the count and gives the exit status."""

passed = failed = 0


def check(ok, what):
    global passed, failed
    if ok:
        passed += 1
    else:
        failed += 1
        print("FAILED:", what)


def summary():
    print(f"{passed} passed, {failed} failed")
    return 1 if failed else 0
