"""A tier's verdict from its per-test results:
.ci/verdict.py NAME IDS XML RC [LOG TEST_TIMEOUT_S BUDGET_S]

IDS: the test ids the tier collected (one per line, ``pytest --collect-only -q``); XML: the
JUnit XML the tier's run wrote (``--junitxml``), possibly missing (a run killed outright);
RC: that run's exit code (``timeout`` gives 124 when it cut the run off at the tier's limit).

Prints every test that failed or errored, every collected test with no result (did not run to
the end), the skips with their reasons, and one line of counts. Exits 0 only when every
collected test passed or was skipped and the run itself exited 0.

A native crash of a pytest-xdist worker (a segfault or abort inside a compiled library, not a
failed assertion) is given one rerun, alone in a fresh process, when LOG (the tier's output)
is given and holds, for each such test, the report of the fatal signal that Python's
faulthandler writes (``Fatal Python error: Segmentation fault``, ``Aborted``, ...). A
per-test timeout ends a worker too but leaves no such report, and a hung test stays a
failure. At most :data:`MAX_RERUNS` tests are rerun, each with TEST_TIMEOUT_S and all within
BUDGET_S. A crashed test that then passes counts as passed and is printed as
``CRASHED, PASSED ON RERUN``; the tier's exit code then no longer decides the verdict (the
crash was what made it nonzero). Any other outcome keeps the tier failed.
"""

import os
import re
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

MAX_RERUNS = 2
"""Most crashed tests rerun in one tier; more crashes than this fail the tier as they are."""

CRASH = "crashed while running"
FATAL_SIGNAL = "Fatal Python error: "


def junit_key(nodeid: str) -> tuple[str, str]:
    """(classname, name) of a test id as pytest's JUnit XML writes them (mangle_test_address)."""
    path, bracket, params = nodeid.partition("[")
    names = path.split("::")
    names[0] = re.sub(r"\.py$", "", names[0].replace("/", "."))
    names[-1] += bracket + params
    return ".".join(names[:-1]), names[-1]


def read_results(xml_path):
    """{(classname, name): (outcome, message)}, outcome passed|failed|error|skipped; None when
    the file is missing or cut short."""
    try:
        root = ET.parse(xml_path).getroot()
    except (OSError, ET.ParseError):
        return None
    results = {}
    for case in root.iter("testcase"):
        key = (case.get("classname", ""), case.get("name", ""))
        outcome, message = "passed", ""
        for child in case:
            if child.tag in ("failure", "error"):
                outcome = "failed" if child.tag == "failure" else "error"
                message = child.get("message") or (child.text or "").strip()
                break
            if child.tag == "skipped":
                outcome, message = "skipped", child.get("message", "")
        prev = results.get(key)
        if prev is None or prev[0] in ("passed", "skipped"):  # a teardown error after a pass
            results[key] = (outcome, message)
    return results


def first_line(text, width=200):
    line = next((ln for ln in str(text).splitlines() if ln.strip()), "")
    return line if len(line) <= width else line[: width - 1] + "…"


def rerun_alone(nodeid, timeout_s, limit_s, xml_path):
    """Outcome (passed|failed|error|skipped|not run) of ``nodeid`` run alone in a new pytest
    process (no xdist, the ini's marker filter off so a slow test is selected too)."""
    cmd = [sys.executable, "-m", "pytest", nodeid, "-o", "addopts=-ra", "-p", "no:cacheprovider",
           f"--timeout={timeout_s}", f"--junitxml={xml_path}", "-q"]
    if os.path.exists(xml_path):
        os.remove(xml_path)  # a crash writes none: a stale one must not be read
    try:
        subprocess.run(cmd, timeout=limit_s, check=False)
    except subprocess.TimeoutExpired:
        return "not run"
    results = read_results(xml_path) or {}
    return results.get(junit_key(nodeid), ("not run", ""))[0]


def rerun_crashes(name, failed, log_path, timeout_s, budget_s):
    """The ids among ``failed`` whose crash a rerun alone did not repeat (see module doc)."""
    crashed = [nodeid for nodeid, outcome, message in failed if CRASH in message]
    if not crashed:
        return []
    with open(log_path, errors="replace") as fh:
        signals = fh.read().count(FATAL_SIGNAL)
    if signals < len(crashed) or len(crashed) > MAX_RERUNS or len(crashed) < len(failed):
        why = (f"{len(crashed)} workers ended, {signals} by a fatal signal (the others: a "
               "per-test timeout)" if signals < len(crashed) else
               f"{len(crashed)} crashes (more than {MAX_RERUNS})" if len(crashed) > MAX_RERUNS
               else "other tests failed too")
        print(f"[{name}] crashed tests not rerun: {why}")
        return []
    recovered, end = [], time.monotonic() + budget_s
    for i, nodeid in enumerate(crashed):
        left = end - time.monotonic()
        if left < 60:
            print(f"[{name}] no time left to rerun {nodeid}")
            break
        t0 = time.monotonic()
        outcome = rerun_alone(nodeid, timeout_s, left, f"{log_path}.rerun{i}.xml")
        took = time.monotonic() - t0
        if outcome == "passed":
            print(f"[{name}] CRASHED, PASSED ON RERUN {nodeid} (alone, {took:.0f} s): its first "
                  "run's worker died in native code")
            recovered.append(nodeid)
        else:
            print(f"[{name}] rerun of crashed {nodeid}: {outcome} ({took:.0f} s)")
    return recovered


def main(name, ids_path, xml_path, rc, log_path=None, timeout_s=300, budget_s=0):
    with open(ids_path) as fh:
        ids = [ln.strip() for ln in fh if ln.strip()]
    results = read_results(xml_path)
    if results is None:
        print(f"[{name}] no readable results in {xml_path} (the run did not start, or was "
              f"killed before it wrote them): every one of its {len(ids)} tests counts as not run")
        results = {}
    failed, not_run, skipped, passed = [], [], [], 0
    for nodeid in ids:
        outcome, message = results.get(junit_key(nodeid), ("not run", ""))
        if outcome == "passed":
            passed += 1
        elif outcome == "skipped":
            skipped.append((nodeid, message))
        elif outcome == "not run":
            not_run.append(nodeid)
        else:
            failed.append((nodeid, outcome, message))
    if failed and log_path and os.path.exists(log_path):
        recovered = rerun_crashes(name, failed, log_path, timeout_s, budget_s)
        if recovered and len(recovered) == len(failed) and not not_run:
            passed += len(recovered)
            failed = []
            rc = 0 if rc == 1 else rc  # 1: tests failed, i.e. the crash
    for nodeid, message in skipped:
        print(f"[{name}] SKIPPED {nodeid}: {first_line(message)}")
    for nodeid, outcome, message in failed:
        hint = ""
        if CRASH in message:
            hint = " (its process ended: past its per-test timeout, or a crash)"
        print(f"[{name}] {outcome.upper()} {nodeid}: {first_line(message)}{hint}")
    for nodeid in not_run:
        print(f"[{name}] DID NOT RUN {nodeid}")
    ok = not failed and not not_run and rc == 0
    why = ""
    if rc == 124:
        why = "; the tier was cut off at its time limit"
    elif rc == 137:
        why = "; the tier was killed at its time limit"
    elif rc != 0 and not failed and not not_run:
        why = f"; pytest exited {rc} with every test accounted for (see its log)"
    print(f"[{name}] {'PASSED' if ok else 'FAILED'}: {passed} passed, {len(skipped)} skipped, "
          f"{len(failed)} failed, {len(not_run)} did not run, of {len(ids)} collected{why}")
    return 0 if ok else 1


if __name__ == "__main__":
    if len(sys.argv) not in (5, 8):
        sys.exit(__doc__)
    extra = (sys.argv[5], int(sys.argv[6]), int(sys.argv[7])) if len(sys.argv) == 8 else ()
    sys.exit(main(sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), *extra))
