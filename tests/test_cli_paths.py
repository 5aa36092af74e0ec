"""The command line end to end at tiny size, where it writes results and where it refuses to:
``jaxgrow gap``; the exit-1 paths (a growth path that fails, a sweep with an unfinished case);
``infer`` from a VTU and from a summary.json; ``--out`` naming an existing file; resuming a
sweep whose settings changed or whose case file was cut short; the atomic writer's error path.
Each asserts the exit code, the one-line message and what was (or was not) written. The CLI is
driven through ``jaxgrow.cli.main`` only."""

import json
import os

import meshio
import numpy as np
import pytest

from jaxgrow import theory
from jaxgrow.cli import main

TINY_SWEEP = ["--n-theta", "32", "--n-r", "4", "--quiet"]


def _files(folder):
    """Every file under folder, as paths relative to it."""
    return sorted(os.path.relpath(os.path.join(d, f), folder)
                  for d, _, names in os.walk(folder) for f in names)


def _one_line(err):
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


@pytest.mark.slow
def test_gap_sweep_end_to_end(tmp_path, capsys):
    """``jaxgrow gap`` on 32×4 with δ/h = 0 and 0.8, up to 0.96 of the closure g: both cases
    crease (and only crease), and crease/g₀ is the same at both gaps (the problem after contact
    is the zero-gap one magnified by g₀ = 1 + δ/B: docs/guide/sweeps.md, "The gap question"), above Hong's
    energetic threshold and below closure; the table, the figure, the CSV and one JSON per case
    are written. (Slow tier: ~45 s; the default tier's sweep through the CLI is
    tests/test_sweep.py's phase sweep.)"""
    out = tmp_path / "gap"
    code = main(["gap", "--ab", "0.6", "--gap", "0,0.8", "--g-max-fraction", "0.96",
                 *TINY_SWEEP, "--out", str(out)])
    stdout, err = capsys.readouterr()
    assert code == 0 and err == "", err
    assert _files(out) == ["cases/ab0.6000_gap0.0000.json", "cases/ab0.6000_gap0.8000.json",
                           "gap.png", "results.csv", "results.json", "sweep.json"]
    rows = json.loads((out / "results.json").read_text())["cases"]
    assert [(r["gap"], r["phase"], r["complete"]) for r in rows] == [(0.0, "crease", True),
                                                                     (0.8, "crease", True)]
    scaled = [r["g_crease_scaled"] for r in rows]
    assert abs(scaled[1] / scaled[0] - 1) < 0.01
    for r in rows:
        assert r["g_crease"] == pytest.approx(r["g_crease_scaled"] * r["g_contact"], rel=1e-12)
        assert theory.g_crease(0.6, r["gap"]) < r["g_crease"] < theory.g_close(0.6, r["gap"])
    csv = (out / "results.csv").read_text().splitlines()
    assert len(csv) == 3 and csv[0].startswith("key,ab,gap,phase")
    assert (out / "gap.png").stat().st_size > 10_000
    table = [ln for ln in stdout.splitlines() if ln.strip().startswith("0.600")]
    assert len(table) == 2 and all(ln.endswith("complete") for ln in table)


def test_a_failed_growth_path_exits_1_and_writes_its_summary(tmp_path, capsys, monkeypatch):
    """A path whose step fails for good (here: Newton capped at 8 iterations and no cut-back
    allowed, so the step to g = 1.2499 near lumen closure, which needs 9, fails): exit 1, one
    line on stderr saying why and where the summary is, a summary flagged "failed" with every
    state accepted before the failure, and final.vtu holding the last of them."""
    import jaxgrow.model as model
    from jaxgrow.solvers.newton import NewtonOptions

    real_init, real_grow = model.ConfinedTube.__init__, model.ConfinedTube.grow

    def init(self, mesh, *args, **kw):
        real_init(self, mesh, *args, **{**kw, "options": NewtonOptions(max_iterations=8)})

    def grow(self, g_max, dg=0.01, **kw):
        return real_grow(self, g_max, dg=dg, **{**kw, "min_dg": dg})

    monkeypatch.setattr(model.ConfinedTube, "__init__", init)
    monkeypatch.setattr(model.ConfinedTube, "grow", grow)
    out = tmp_path / "run"
    code = main(["grow", "--ab", "0.6", "--g-max", "1.2499", "--n-theta", "32", "--n-r", "4",
                 "--quiet", "--out", str(out)])
    line = _one_line(capsys.readouterr().err)
    assert code == 1
    assert line.startswith("jaxgrow grow: failed: step to g=1.249900 failed")
    assert "max_iterations" in line and line.endswith(f"(summary written to {out})")
    assert _files(out) == ["final.vtu", "summary.json"]
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and s["message"] in line
    assert len(s["g"]) == 25 and s["g"][-1] == pytest.approx(1.2399, abs=1e-3)
    assert max(s["newton_iterations"]) <= 8
    from jaxgrow.io import read_vtu_field_data

    assert read_vtu_field_data(out / "final.vtu")["g"] == s["g"][-1]


def test_a_sweep_with_an_unfinished_case_exits_1_after_writing_the_others(tmp_path, capsys,
                                                                          monkeypatch):
    """One of two cases fails (an injected error in its run): exit 1, one line on stderr naming
    the unfinished case and why; the table still lists both (the failed one not complete, phase
    undetermined), and each case has its JSON."""
    from jaxgrow import sweep

    real = sweep.run_case

    def run_case(case, settings, smooth=None, progress=None):
        if case.ab == 0.6:
            raise RuntimeError("injected failure")
        return real(case, settings, smooth, progress)

    monkeypatch.setattr(sweep, "run_case", run_case)
    out = tmp_path / "phase"
    code = main(["phase", "--ab", "0.5,0.6", "--g-max-fraction", "0.88", *TINY_SWEEP,
                 "--out", str(out)])
    line = _one_line(capsys.readouterr().err)
    assert code == 1
    assert line.startswith("jaxgrow phase: 1 of 2 cases did not finish")
    assert "ab0.6000_gap0.0000: RuntimeError: injected failure" in line
    assert _files(out) == ["cases/ab0.5000_gap0.0000.json", "cases/ab0.6000_gap0.0000.json",
                           "phase.png", "results.csv", "results.json", "sweep.json"]
    rows = {r["ab"]: r for r in json.loads((out / "results.json").read_text())["cases"]}
    assert rows[0.5]["complete"] and rows[0.5]["phase"] == "none"
    assert not rows[0.6]["complete"] and rows[0.6]["phase"] == "undetermined"
    assert rows[0.6]["status"] == "failed"


def _grow_32x4(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["grow", "--ab", "0.6", "--g-max", "1.1", "--n-theta", "32", "--n-r", "4",
                 "--quiet", "--out", str(run)]) == 0
    capsys.readouterr()
    return run


def _infer(tmp_path, capsys, observed, *extra):
    """``jaxgrow infer`` (uniform growth, 32×4 fit mesh): exit 0, nothing on stderr,
    estimate.json and fit.png written, the estimate printed; returns estimate.json."""
    out = tmp_path / f"fit_{observed.parent.name}_{observed.name}"
    code = main(["infer", "--observed", str(observed), *extra, "--n-theta", "32", "--n-r", "4",
                 "--out", str(out)])
    stdout, err = capsys.readouterr()
    # stderr: the fit's progress, one line per iteration, and no warning
    assert code == 0 and err and all(ln.startswith("[") and "/40] loss=" in ln
                                     for ln in err.splitlines()), err
    assert _files(out) == ["estimate.json", "fit.png"]
    est = json.loads((out / "estimate.json").read_text())
    assert est["ab"] == pytest.approx(0.6, abs=1e-12) and est["observed"] == str(observed)
    assert est["identifiability"]["identifiable"], est["identifiability"]
    assert est["loss_history"][-1] < est["loss_history"][0]
    assert json.loads(stdout.strip().splitlines()[-1])["value"] == est["value"]
    return est


@pytest.mark.timeout(600)
def test_infer_fits_g_from_a_vtu_and_from_its_summary(tmp_path, capsys):
    """The default tier's growth fit: ``jaxgrow grow`` to g = 1.1 on 32×4, then ``jaxgrow
    infer`` on the same mesh from its final.vtu (the inner loop of the deformed mesh) and from
    its summary.json (which reads the final.vtu beside it; A/B comes from the file): both
    recover the g that made the state to 1e-9, within the σ the fit reports (the model
    reproduces its own data, so only the optimiser's tolerance is left: measured 4e-14)."""
    run = _grow_32x4(tmp_path, capsys)
    for observed in (run / "final.vtu", run / "summary.json"):
        est = _infer(tmp_path, capsys, observed)
        error = abs(est["value"]["g"] - 1.1)
        assert error < 1e-9 and error < est["sigma"]["g"], (observed.name, est["value"])


@pytest.mark.slow
def test_infer_fits_the_closed_form_lumen_and_a_summary_without_its_vtu(tmp_path, capsys):
    """``jaxgrow infer`` on 32×4 from a CSV of 32 points on the closed-form lumen, radius
    a(g = 1.1) of the incompressible axisymmetric state (--ab given): g within 1e-4 (measured
    2.2e-5: the 32×4 tube's lumen misses the closed form by 7e-5 relative) and within the σ
    the fit reports. From a summary.json alone (no final.vtu beside it) the observation is its
    last inner radius, and the fit recovers the g of the run. (Slow tier: each is a fit of
    its own, ~40 s of compilation.)"""
    a = float(theory.inner_radius(1.1, 0.6))
    t = np.linspace(0, 2 * np.pi, 32, endpoint=False)
    csv = tmp_path / "lumen.csv"
    csv.write_text("x,y\n" + "\n".join(f"{float(a * np.cos(s))!r},{float(a * np.sin(s))!r}"
                                         for s in t) + "\n")
    est = _infer(tmp_path, capsys, csv, "--ab", "0.6")
    error = abs(est["value"]["g"] - 1.1)
    assert error < 1e-4 and error < est["sigma"]["g"], est["value"]
    run = _grow_32x4(tmp_path, capsys)
    alone = tmp_path / "alone"
    alone.mkdir()
    (alone / "summary.json").write_text((run / "summary.json").read_text())
    est = _infer(tmp_path, capsys, alone / "summary.json")
    assert abs(est["value"]["g"] - 1.1) < 1e-5, est["value"]


@pytest.mark.parametrize("argv", [
    ["grow", "--ab", "0.6", "--g-max", "1.05"],
    ["figures", "base"],
    ["figures", "evolution"],
    ["paper", "--quick"],
    ["phase", "--ab", "0.6"],
    ["gap", "--gap", "0,0.8"],
    ["onset", "--ab", "0.6", "--kind", "crease"],
    ["infer", "--observed", "OBS", "--ab", "0.6"],
], ids=lambda a: " ".join(a[:2]))
def test_out_naming_an_existing_file_is_refused(tmp_path, capsys, argv):
    """``--out`` names a file: exit 2, one line naming --out and the file, the file untouched
    and nothing else written."""
    target = tmp_path / "taken"
    target.write_text("not a folder\n")
    obs = tmp_path / "obs.csv"
    t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    obs.write_text("x,y\n" + "\n".join(f"{0.47 * np.cos(a)},{0.47 * np.sin(a)}" for a in t))
    argv = [str(obs) if a == "OBS" else a for a in argv]
    before = _files(tmp_path)
    code = main([*argv, "--out", str(target)])
    line = _one_line(capsys.readouterr().err)
    assert code == 2
    assert line == f"jaxgrow {argv[0]}: error: --out must be a folder; {str(target)!r} is a file"
    assert target.read_text() == "not a folder\n" and _files(tmp_path) == before


def _case_file(out):
    return out / "cases" / "ab0.5000_gap0.0000.json"


def _without_timing(r):
    return {k: v for k, v in r.items() if k != "timing"}


def test_a_resumed_sweep_reruns_a_case_whose_file_is_cut_short(tmp_path, capsys):
    """A case file cut short (a run killed mid-write by something other than the atomic
    writer, a disk that filled up) is not a finished case: the rerun runs that case again and
    replaces the file with the same result as the first run."""
    out = tmp_path / "phase"
    argv = ["phase", "--ab", "0.5", "--g-max-fraction", "0.88", *TINY_SWEEP, "--out", str(out)]
    assert main(argv) == 0
    first = json.loads(_case_file(out).read_text())
    _case_file(out).write_text(_case_file(out).read_text()[:200])
    capsys.readouterr()
    assert main(argv) == 0
    assert capsys.readouterr().err == ""
    assert json.loads((out / "sweep.json").read_text())["skipped"] == 0
    assert _without_timing(json.loads(_case_file(out).read_text())) == _without_timing(first)
    assert not [f for f in _files(out) if os.path.basename(f).startswith(".tmp")]


def test_a_resumed_sweep_with_other_settings_is_refused(tmp_path, capsys):
    """Rerun into the same --out with another imperfection: refused before any work (exit 2,
    one line naming the field that differs, old → new), the folder as it was; --overwrite
    replaces it, and the case file and table then carry the new settings; rerun once more
    with those settings, the case is skipped (resumed)."""
    out = tmp_path / "phase"
    base = ["phase", "--ab", "0.5", "--g-max-fraction", "0.88", *TINY_SWEEP, "--out", str(out)]
    assert main(base) == 0
    assert json.loads(_case_file(out).read_text())["settings"]["imperfection"] == 0.01
    capsys.readouterr()
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*")}
    assert main([*base, "--imperfection", "0.02"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "imperfection: 0.01 → 0.02" in err
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*")} == before
    assert main([*base, "--imperfection", "0.02", "--overwrite"]) == 0
    assert json.loads((out / "sweep.json").read_text())["skipped"] == 0
    assert json.loads(_case_file(out).read_text())["settings"]["imperfection"] == 0.02
    assert json.loads((out / "results.json").read_text())["settings"]["imperfection"] == 0.02
    assert main([*base, "--imperfection", "0.02"]) == 0
    assert json.loads((out / "sweep.json").read_text())["skipped"] == 1
    assert capsys.readouterr().err == ""


def test_atomic_writer_leaves_the_old_file_and_no_temporary_on_error(tmp_path):
    """An error inside ``atomic_write`` (or while ``write_json`` serialises) propagates, leaves
    an existing file as it was, creates no file where there was none, and removes its
    temporary file; the "path" mode does the same with whatever was written to the path."""
    from jaxgrow.io import atomic_write, write_json, write_vtu

    old = tmp_path / "old.json"
    old.write_text('{"kept": true}\n')
    with pytest.raises(TypeError):
        write_json(old, {"a": 1, "b": object()})  # not serialisable: fails mid-dump
    assert old.read_text() == '{"kept": true}\n'
    with pytest.raises(RuntimeError, match="stop"):
        with atomic_write(tmp_path / "new.txt") as fh:
            fh.write("half")
            raise RuntimeError("stop")
    with pytest.raises(KeyboardInterrupt):
        with atomic_write(tmp_path / "new.bin", "wb") as fh:
            fh.write(b"half")
            raise KeyboardInterrupt
    with pytest.raises(RuntimeError, match="stop"):
        with atomic_write(tmp_path / "new.vtu", "path") as tmp:
            with open(tmp, "w") as fh:
                fh.write("half")
            raise RuntimeError("stop")
    # the rename itself fails: the target is a folder
    (tmp_path / "folder.json").mkdir()
    with pytest.raises(OSError):
        write_json(tmp_path / "folder.json", {"a": 1})
    assert _files(tmp_path) == ["old.json"]
    # write_vtu refuses bad field data before it writes anything
    import jaxgrow as jg

    mesh = jg.annulus_mesh(0.6, 32, 4)
    with pytest.raises(ValueError, match="field_data"):
        write_vtu(tmp_path / "state.vtu", mesh, np.zeros(mesh.n_dofs), {},
                  field_data={"g": np.zeros((2, 2))})
    assert _files(tmp_path) == ["old.json"]
    # and a good write is complete and readable
    write_vtu(tmp_path / "state.vtu", mesh, np.zeros(mesh.n_dofs), {"J": np.ones(mesh.n_elements)},
              field_data={"g": 1.0})
    assert meshio.read(tmp_path / "state.vtu").points.shape == (mesh.n_nodes, 3)
    assert _files(tmp_path) == ["old.json", "state.vtu"]


def test_a_killed_writers_temporary_files_are_removed_and_nothing_else(tmp_path):
    """A process killed inside ``atomic_write`` leaves its ``.tmp-*`` file (no ``finally``
    runs on SIGKILL); ``remove_unfinished_writes`` deletes exactly those, counting them."""
    import subprocess
    import sys

    from jaxgrow.io import remove_unfinished_writes

    (tmp_path / "a.json").write_text("{}")
    (tmp_path / ".hidden").write_text("kept")
    code = ("import os, signal; from jaxgrow.io import atomic_write\n"
            f"with atomic_write({str(tmp_path / 'b.json')!r}) as fh:\n"
            "    fh.write('{'); fh.flush(); os.kill(os.getpid(), signal.SIGKILL)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True)
    assert r.returncode == -9
    left = [p.name for p in tmp_path.iterdir() if p.name.startswith(".tmp-")]
    assert len(left) == 1 and left[0].endswith(".json")
    assert remove_unfinished_writes(tmp_path) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == [".hidden", "a.json"]
