"""The command line's refusals and failure paths (jaxgrow.cli.refusals, jaxgrow.cli.outputs).

Every case of ``jaxgrow.cli.refusals.CASES`` is run through ``main`` with the entry points of
real work replaced by ones that raise, and must: exit 2, print nothing on stdout and exactly
one line on stderr naming its subcommand, start no solve, write nothing, and take no more
than a few seconds (the bound separates a refusal from a run; it is not a timing benchmark).
"""

from __future__ import annotations

import json
import os
import re
import stat

import pytest

from jaxgrow.cli import main
from jaxgrow.cli import refusals as rf

HERE = os.path.dirname(os.path.abspath(__file__))
DOCS = os.path.join(HERE, "..", "docs", "refusals.md")


@pytest.fixture(scope="module")
def outcomes():
    return rf.run_all()


def test_the_catalogue_covers_every_class_and_subcommand():
    """Each class of the issue, and every subcommand with an output folder in the output
    path class; each case listed once."""
    kinds = {k for k, _ in rf.CASES}
    assert kinds == {"output path", "upper bound", "memory", "input not trusted",
                     "unknown option", "option without effect", "earlier results",
                     "not available"}
    out_cmds = {c.split()[0] for k, c in rf.CASES if k == "output path"}
    assert out_cmds == {"grow", "figures", "paper", "phase", "gap", "infer", "onset"}
    assert {c.split()[0] for k, c in rf.CASES if k == "unknown option"} == {
        "theory", "grow", "figures", "paper", "check", "stability", "onset", "infer", "phase", "gap"}
    assert len({c for _, c in rf.CASES}) == len(rf.CASES)


@pytest.mark.parametrize("index", range(len(rf.CASES)))
def test_each_refusal_keeps_the_contract(outcomes, index):
    o = outcomes[index]
    sub = o["command"].split("jaxgrow ", 1)[1].split()[0]
    lines = o["stderr"].strip().splitlines()
    assert o["code"] == 2, o
    assert not o["work_started"], o
    assert o["stdout"] == ""
    assert len(lines) == 1 and lines[0].startswith(f"jaxgrow {sub}: error: "), o["stderr"]
    assert o["written"] == [], o["written"]
    assert o["seconds"] < 20.0, o


def test_the_docs_table_is_the_one_the_code_gives(outcomes):
    text = open(DOCS, encoding="utf-8").read()
    start = text.index("<!-- the table: python -m jaxgrow.cli.refusals -->\n")
    start = text.index("\n", start) + 1
    end = text.index("<!-- end of the table -->")
    assert text[start:end] == rf.markdown_table(outcomes), \
        "docs/refusals.md is stale: regenerate its table with python -m jaxgrow.cli.refusals"


def test_a_work_sentinel_catches_a_case_that_passes_its_checks(tmp_path):
    """The harness itself: a valid command reaches the stand-in and is reported as work
    started (so a missing check cannot pass as a refusal)."""
    (o,) = rf.run_all([("control", "grow --ab 0.6 --g-max 1.05 --out {new}")])
    assert o["work_started"] and o["code"] is None


def test_theory_below_contact_prints_no_warning(capsys):
    """The closed forms at g < 1 (before contact): values, and nothing on stderr."""
    assert main(["theory", "--ab", "0.6", "--g", "0.5", "--json"]) == 0
    out, err = capsys.readouterr()
    d = json.loads(out)
    assert err == "" and d["inner_radius"] == pytest.approx(0.3, abs=1e-15)
    assert d["sigma_tt_inner"] == 0.0 and d["sigma_rr_outer"] == 0.0


def test_warnings_are_one_line_on_stderr_once(monkeypatch, capsys):
    """A warning raised twice inside a subcommand: one line, with the subcommand's name."""
    import warnings

    from jaxgrow.cli import theory

    def noisy(args):
        for _ in range(2):
            warnings.warn("first line\n  second line", RuntimeWarning, stacklevel=1)
        print("{}")
        return 0

    monkeypatch.setattr(theory, "run", noisy)
    assert main(["theory", "--ab", "0.6"]) == 0
    out, err = capsys.readouterr()
    assert out == "{}\n"
    assert err == "jaxgrow theory: warning: first line second line\n"


GROW_TINY = ["grow", "--ab", "0.6", "--g-max", "1.02", "--steps", "1", "--n-theta", "32",
             "--n-r", "4", "--quiet"]


def test_a_failure_after_the_work_started_leaves_its_reason(tmp_path, monkeypatch, capsys):
    """An exception in the solve: exit 1, one stderr line naming failure.json, and that file
    in --out with the error and the command line."""
    from jaxgrow.cli import grow

    def broken(args, mesh, progress):
        raise RuntimeError("the solver broke")

    monkeypatch.setattr(grow, "_solve", broken)
    out = tmp_path / "run"
    assert main([*GROW_TINY, "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "failure.json" in err[0] and "the solver broke" in err[0]
    rec = json.loads((out / "failure.json").read_text())
    assert rec["error"] == "RuntimeError: the solver broke" and rec["subcommand"] == "grow"
    # an accepted rerun removes the stale failure record
    monkeypatch.undo()
    assert main([*GROW_TINY, "--out", str(out)]) == 0
    assert not (out / "failure.json").exists() and (out / "summary.json").exists()


def test_grow_keeps_its_path_when_the_folder_fills_up(tmp_path, monkeypatch, capsys):
    """final.vtu cannot be written (no space): exit 1, and the path's summary is both in
    --out (written first) and, as the message says, in the temporary folder."""
    from jaxgrow.cli import grow

    def full(args, tube, path):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(grow, "_write_final", full)
    out = tmp_path / "run"
    assert main([*GROW_TINY, "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "No space left on device" in err[0]
    spare = re.search(r"summary is in (\S+)$", err[0]).group(1)
    kept = json.loads(open(spare).read())
    os.remove(spare)
    assert kept["g"] == json.loads((out / "summary.json").read_text())["g"]
    assert kept["g"][-1] == pytest.approx(1.02, abs=1e-12)


@pytest.mark.parametrize("mask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_results_files_get_the_users_umask(tmp_path, mask, mode):
    from jaxgrow.io import write_json

    old = os.umask(mask)
    try:
        write_json(tmp_path / "r.json", {"a": 1})
    finally:
        os.umask(old)
    assert stat.S_IMODE(os.stat(tmp_path / "r.json").st_mode) == mode


def test_overwrite_removes_the_earlier_runs_files(tmp_path, capsys):
    """--overwrite onto an earlier grow: its snapshot files (no longer asked for) are gone."""
    out = tmp_path / "run"
    assert main([*GROW_TINY, "--snapshots", "1.02", "--out", str(out)]) == 0
    assert (out / "snapshot_g1.0200.vtu").exists()
    assert main([*GROW_TINY, "--out", str(out)]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert main([*GROW_TINY, "--out", str(out), "--overwrite"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["final.vtu", "summary.json"]


def test_a_failure_without_an_output_folder_leaves_its_reason_in_the_temporary_folder(
        monkeypatch, capsys):
    """stability has no --out: an exception in its FE part gives one line naming the record
    in the temporary folder (with the traceback), exit 1, never a bare traceback."""
    from jaxgrow import stability

    def broken(*args, **kwargs):
        raise ZeroDivisionError("inside the eigen-solve")

    monkeypatch.setattr(stability, "stability_report", broken)
    assert main(["stability", "--ab", "0.6", "--n-theta", "32", "--n-r", "4", "--quiet"]) == 1
    out, err = capsys.readouterr()
    (line,) = err.strip().splitlines()
    assert out == "" and "ZeroDivisionError: inside the eigen-solve" in line
    path = re.search(r"are in (\S+failure\.json)", line).group(1)
    rec = json.loads(open(path).read())
    os.remove(path)
    assert rec["subcommand"] == "stability" and "ZeroDivisionError" in "".join(rec["traceback"])
