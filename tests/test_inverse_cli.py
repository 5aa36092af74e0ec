"""``jaxgrow infer``: bad observations give a one-line error naming the problem, exit 2,
nothing written; a good CSV gives an estimate close to the value that made it."""

import json

import numpy as np
import pytest

from jaxgrow.cli import main

# Input validation runs in the default suite; the fit itself in the slow tier.


def _csv(tmp_path, rows, header="x,y"):
    p = tmp_path / "obs.csv"
    p.write_text("\n".join([header] + [",".join(str(v) for v in r) for r in rows]) + "\n")
    return str(p)


def _circle(n=40, r=0.475):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([r * np.cos(t), r * np.sin(t)], 1)


@pytest.mark.parametrize("rows,msg", [
    ([], "empty"),
    ([[float("nan"), 0.1]] * 20, "non-finite"),
    ([[0.1, 0.2, 0.3]] * 20, "2 columns"),
    (_circle(5).tolist(), "too few"),
    (_circle(40)[:15].tolist(), "not closed"),
])
def test_bad_observation_exit_2(tmp_path, capsys, rows, msg):
    out = tmp_path / "out"
    rc = main(["infer", "--observed", _csv(tmp_path, rows), "--ab", "0.6", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert msg in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_missing_file_and_bad_params(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["infer", "--observed", str(tmp_path / "nope.csv"), "--ab", "0.6", "--out", str(out)]) == 2
    assert "no such file" in capsys.readouterr().err
    f = _csv(tmp_path, _circle().tolist())
    assert main(["infer", "--observed", f, "--ab", "0.6", "--params", "spline:3", "--out", str(out)]) == 2
    assert "--params" in capsys.readouterr().err
    assert main(["infer", "--observed", f, "--ab", "0.6", "--contour-refine", "0",
                 "--out", str(out)]) == 2
    assert "--contour-refine" in capsys.readouterr().err
    assert not out.exists()


def test_infer_anisotropic_stdout_is_json_and_warnings_go_to_stderr(tmp_path, capsys):
    """An anisotropic fit of an axisymmetric contour: stdout is one JSON object (σ = ∞ as
    null), the non-identifiable direction is one warning line on stderr (beside the progress
    lines of the fit's iterations), and the estimate
    keeps g_r = g_θ (the direction it cannot see held at its start) with the product of the
    closed form a(g)² = 1 − g_r g_θ (1 − A²)."""
    a = np.sqrt(1 - 1.1025 * 0.64)  # g_r g_θ = 1.05²
    f = _csv(tmp_path, _circle(64, a).tolist())
    out = tmp_path / "out"
    rc = main(["infer", "--observed", f, "--ab", "0.6", "--params", "anisotropic",
               "--n-theta", "32", "--n-r", "4", "--out", str(out)])
    stdout, err = capsys.readouterr()
    assert rc == 0
    d = json.loads(stdout)
    assert d["identifiable"] is False and d["sigma"]["g_r"] is None
    assert d["value"]["g_r"] == pytest.approx(d["value"]["g_theta"], rel=1e-5)
    assert d["value"]["g_r"] * d["value"]["g_theta"] == pytest.approx(1.1025, rel=3e-3)
    lines = err.strip().splitlines()
    warnings = [ln for ln in lines if not ln.startswith("[")]
    assert warnings == ["jaxgrow infer: warning: not identifiable from this observation: "
                        "-0.707·ln g_r +0.707·ln g_theta (σ = ∞; see estimate.json)"]
    # the rest: one progress line per fit iteration, counted against --max-steps (40)
    steps = [ln for ln in lines if ln.startswith("[")]
    assert steps and all(ln.split("]")[0].endswith("/40") and "loss=" in ln for ln in steps)
    assert [int(ln[1:].split("/")[0]) for ln in steps] == list(range(1, len(steps) + 1))
    est = json.loads((out / "estimate.json").read_text())
    assert est["identifiability"]["frozen_at_start"] == ["-0.707·ln g_r +0.707·ln g_theta"]
    assert est["wall_contact"]["n_in_contact"] == est["wall_contact"]["n_outer"] == 32


def test_infer_refuses_a_summary_of_an_unfinished_run(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "summary.json").write_text(json.dumps({
        "status": "max_steps", "message": "reached max_steps", "inner_radius": [0.6, 0.5],
        "parameters": {"ab": 0.6, "gap": 0.0}}))
    out = tmp_path / "out"
    assert main(["infer", "--observed", str(run / "summary.json"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "did not finish" in err and "max_steps" in err and not out.exists()
