"""A tier's verdict from its per-test results: .ci/verdict.py NAME IDS XML RC

IDS: the test ids the tier collected (one per line, ``pytest --collect-only -q``); XML: the
JUnit XML the tier's run wrote (``--junitxml``), possibly missing (a run killed outright);
RC: that run's exit code (``timeout`` gives 124 when it cut the run off at the tier's limit).

Prints every test that failed or errored, every collected test with no result (did not run to
the end), the skips with their reasons, and one line of counts. Exits 0 only when every
collected test passed or was skipped and the run itself exited 0.
"""

import re
import sys
import xml.etree.ElementTree as ET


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


def main(name, ids_path, xml_path, rc):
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
    for nodeid, message in skipped:
        print(f"[{name}] SKIPPED {nodeid}: {first_line(message)}")
    for nodeid, outcome, message in failed:
        hint = ""
        if "crashed while running" in message:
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
    if len(sys.argv) != 5:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])))
