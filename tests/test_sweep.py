"""Sweeps (jaxgrow.sweep, jaxgrow phase / gap): batching, resumability, the gap scaling."""

import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from jaxgrow import sweep, theory
from jaxgrow.sweep import Case, SweepSettings

TINY = SweepSettings(n_theta=32, n_r=4)


def test_parse_range():
    assert sweep.parse_range("0.5:0.9:5") == pytest.approx([0.5, 0.6, 0.7, 0.8, 0.9])
    assert sweep.parse_range("0.6") == [0.6]
    assert sweep.parse_range("0,0.4, 0.8") == [0.0, 0.4, 0.8]
    for bad in ("0.5:0.9", "a:b:3", "0.5:0.9:0", "x"):
        with pytest.raises(ValueError, match="start:stop:count"):
            sweep.parse_range(bad)


def test_bad_settings_and_cases_are_refused():
    with pytest.raises(ValueError, match="dg"):
        SweepSettings(dg=0.0)
    with pytest.raises(ValueError, match="imperfection"):
        SweepSettings(imperfection=0.3)
    with pytest.raises(ValueError):
        Case(1.2)
    with pytest.raises(ValueError):
        Case(0.6, -0.1)


@pytest.fixture(scope="module")
def smooth_pair():
    cases = [Case(0.6), Case(0.7), Case(0.6, 0.8)]
    return cases, sweep.smooth_stage(cases, TINY, "vmap"), sweep.smooth_stage(cases, TINY,
                                                                               "sequential")


def test_vmapped_smooth_stage_equals_sequential(smooth_pair):
    cases, vm, sq = smooth_pair
    for c, a, b in zip(cases, vm, sq):
        assert a["g"] == b["g"], c            # the same steps, accepted at the same g
        assert a["reason"][:20] == b["reason"][:20]
        # the last state lies just before the crease, where the Hessian is nearly singular:
        # two converged solves (scaled residual ≤ 1e-9) may differ there by ~1e-9/λ_min
        # (measured 5e-8 at A/B 0.7, g 1.29; 4e-15 for the other two cases)
        np.testing.assert_allclose(a["y"], b["y"], rtol=0, atol=1e-6)
        np.testing.assert_allclose(a["min_groove_angle_deg"], b["min_groove_angle_deg"],
                                   atol=1e-6)


SHARDED_SCRIPT = """
import json, sys
import jax
jax.config.update("jax_enable_x64", True)
from jaxgrow import sweep
from jaxgrow.model import ConfinedTube
from jaxgrow.smooth_stage import SmoothStepper
from jaxgrow.sweep import Case, SweepSettings
assert jax.local_device_count() == 2, jax.local_devices()
cases, settings = [Case(0.6), Case(0.7), Case(0.6, 0.8)], SweepSettings(n_theta=32, n_r=4)
stepper = SmoothStepper(ConfinedTube(settings.mesh(cases[0]), kappa=settings.kappa))
out = sweep.smooth_stage(cases, settings, "vmap", stepper)
json.dump({"n_devices": stepper.n_devices, "g": [o["g"] for o in out],
           "y": [o["y"].tolist() for o in out]}, sys.stdout)
"""


@pytest.mark.slow
def test_vmapped_smooth_stage_sharded_over_two_devices_equals_one(smooth_pair):
    # the batch of three cases split over two (host) devices by shard_map, padded to four:
    # the same accepted steps and states as the unsharded vmapped batch. Not bitwise (a
    # per-device batch of two is another compiled program): the last state lies just before
    # the crease, where two converged solves may differ by ~1e-9/λ_min (measured 5.5e-9)
    cases, vm, _ = smooth_pair
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2",
               JAX_PLATFORMS="cpu")
    run = subprocess.run([sys.executable, "-c", SHARDED_SCRIPT], capture_output=True, text=True,
                         env=env, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    got = json.loads(run.stdout)
    assert got["n_devices"] == 2
    for c, a, g, y in zip(cases, vm, got["g"], got["y"]):
        assert g == a["g"], c
        np.testing.assert_allclose(np.asarray(y), a["y"], rtol=0, atol=1e-6)


def test_smooth_stage_follows_the_closed_form_and_scales_with_the_gap(smooth_pair):
    cases, vm, _ = smooth_pair
    # every accepted state's lumen area against π a(g)² of the closed form (axisymmetric):
    # the lumen is a 32-gon, whose area falls short of its circle's by (2π/32)²/6 = 6.4e-3
    # (measured 6.2e-3)
    for c, s in zip(cases, vm):
        g = np.asarray(s["g"][: max(3, len(s["g"]) // 2)])
        a = theory.inner_radius(g, c.ab, c.gap)
        np.testing.assert_allclose(s["lumen_area"][: len(g)], np.pi * a**2, rtol=1e-2)
    # after contact the gap case is the zero-gap case magnified by g₀ = 1 + δ/B: at equal
    # s = g/g₀ its lumen area is g₀² times larger, up to the barrier: d̂ and the start's d̂/2
    # shrink are fixed in reference units, and the equilibrium wall gap (~d̂) moves a(g) by
    # Rc·gap/a; measured 1.8e-4 relative at δ/h = 0.8 on this mesh
    z, d = vm[0], vm[2]
    g0 = cases[2].g_contact
    n = min(len(z["g"]), len(d["g"]))
    np.testing.assert_allclose(np.asarray(d["g"][:n]) / g0, z["g"][:n], rtol=1e-12)
    np.testing.assert_allclose(np.asarray(d["lumen_area"][:n]) / g0**2, z["lumen_area"][:n],
                               rtol=5e-4)


def test_failed_case_is_recorded_and_the_batch_goes_on(monkeypatch):
    calls = []

    def boom(case, settings, smooth=None, progress=None):
        calls.append(case.key)
        if case.ab == 0.6:
            raise RuntimeError("injected failure")
        return real(case, settings, smooth, progress)

    real = sweep.run_case
    monkeypatch.setattr(sweep, "run_case", boom)
    s = SweepSettings(n_theta=32, n_r=4, g_max_fraction=0.88)
    out = sweep.run_batch([Case(0.6), Case(0.5)], s)
    assert calls == ["ab0.6000_gap0.0000", "ab0.5000_gap0.0000"]
    assert out[0]["status"] == "failed" and "injected failure" in out[0]["message"]
    assert out[0]["phase"] == "undetermined" and not out[0]["complete"]
    # the other case ran: it stopped at g_max = 0.88·g_close, before any crease
    assert out[1]["complete"] and out[1]["phase"] == "none"
    assert out[1]["g_end"] == pytest.approx(0.88 * theory.g_close(0.5), rel=1e-12)


def _run_cli(args, **kw):
    return subprocess.run([sys.executable, "-m", "jaxgrow", *args], capture_output=True,
                          text=True, **kw)


def test_cli_rejects_bad_input(tmp_path, capsys):
    from jaxgrow.cli import main

    for args, what in ((["phase", "--ab", "0.5:1.2:3"], "--ab"),
                       (["phase", "--ab", "0.6", "--gap", "-1"], "--gap"),
                       (["gap", "--gap", "0:1:0"], "start:stop:count"),
                       (["phase", "--ab", "0.6", "--n-theta", "33"], "--n-theta"),
                       (["phase", "--ab", "0.6", "--workers", "2", "--scheduler", "x"], "not both")):
        assert main([*args, "--out", str(tmp_path / "x")]) == 2, args
        err = capsys.readouterr().err
        assert what in err and err.count("\n") == 1, err
    assert not (tmp_path / "x").exists()


SMALL = ["--n-theta", "32", "--n-r", "4", "--g-max-fraction", "0.88", "--batch-size", "1"]


def test_killed_sweep_resumes_to_the_same_results(tmp_path):
    # uninterrupted reference run, in this process
    cases = [Case(0.5), Case(0.6)]
    s = SweepSettings(n_theta=32, n_r=4, g_max_fraction=0.88)
    ref = tmp_path / "ref"
    sweep.run_sweep(cases, s, ref, batch_size=1)
    # the CLI, killed once its first case is written, then rerun with the same --out
    out = tmp_path / "run"
    args = ["phase", "--ab", "0.5,0.6", *SMALL, "--out", str(out), "--quiet"]
    p = subprocess.Popen([sys.executable, "-m", "jaxgrow", *args], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE)
    t0 = time.time()
    # a case file is written as ".tmp-*.json" and then renamed: only a renamed one counts
    def finished():
        return [f for f in (out / "cases").glob("*.json") if not f.name.startswith(".")]

    while not finished() and time.time() - t0 < 300:
        time.sleep(0.2)
    p.kill()
    p.wait()
    assert len(finished()) == 1
    # a write cut off before its rename, as a kill at another moment leaves it
    (out / "cases" / ".tmp-cut.json").write_text('{"settings": ')
    r = _run_cli(args)
    assert r.returncode == 0, r.stderr
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["skipped"] >= 1
    for name in ("results.json", "results.csv"):
        assert (out / name).read_text() == (ref / name).read_text(), name
    assert not [f for f in os.listdir(out / "cases") if f.startswith(".tmp")]
    rows = json.loads((out / "results.json").read_text())["cases"]
    assert [r["ab"] for r in rows] == [0.5, 0.6]
    assert (out / "phase.png").stat().st_size > 10_000


@pytest.mark.slow
def test_vmapped_sweep_and_single_runs_give_the_same_events(monkeypatch):
    """With KLU (named: JAXGROW_LINEAR_SOLVER). The smooth stage ends just before the crease,
    where the Hessian is nearly singular and the last state carries round-off amplified by
    1/λ_min; the contact stage starts there. With PARDISO the vmapped and the single smooth
    stage of A/B = 0.65 end 2e-6 B apart and the crease event then differs by a step (1.25
    against 1.2428, measured); with KLU they agree to 1e-8."""
    monkeypatch.setenv("JAXGROW_LINEAR_SOLVER", "klu")
    cases = [Case(0.6), Case(0.65)]
    batch = sweep.run_batch(cases, TINY, "vmap")
    for c, b in zip(cases, batch):
        single = sweep.run_case(c, TINY)
        assert b["phase"] == single["phase"] == "crease"
        for k, v in b["events"].items():
            assert (v is None) == (single["events"][k] is None), k
            if v is not None:
                assert abs(v - single["events"][k]) <= 1e-8, (k, v, single["events"][k])


@pytest.mark.slow
def test_critical_g_scales_with_the_contact_growth_ratio():
    # quasi-static, scale-free material: with a gap the problem after contact is the zero-gap
    # one magnified by g₀ = 1 + δ/B, so crease/g₀ must not depend on δ/h
    cases = [Case(0.6, d) for d in (0.0, 0.4, 0.8, 1.2)]
    res = sweep.run_batch(cases, TINY, "vmap")
    scaled = [r["events_scaled"]["crease"] for r in res]
    assert all(v is not None for v in scaled)
    assert max(scaled) / min(scaled) - 1 < 0.01
    # and the zero-gap value sits above the energetic (Hong) threshold, below Biot's
    assert 1.1251 < scaled[0] < 1.25


@pytest.mark.slow
def test_local_cluster_gives_the_same_results(tmp_path):
    args = ["phase", "--ab", "0.5,0.6", *SMALL, "--quiet"]
    r1 = _run_cli([*args, "--out", str(tmp_path / "local")])
    r2 = _run_cli([*args, "--workers", "2", "--out", str(tmp_path / "dask")])
    assert r1.returncode == 0 and r2.returncode == 0, (r1.stderr, r2.stderr)
    for name in ("results.json", "results.csv"):
        assert (tmp_path / "local" / name).read_text() == (tmp_path / "dask" / name).read_text()
    meta = json.loads((tmp_path / "dask" / "sweep.json").read_text())
    assert meta["dask"]["workers"] == 2


def test_a_failed_case_is_run_again_on_resume(tmp_path, monkeypatch):
    """A case that failed (an exception) is recorded, and the next run_sweep into the same
    folder runs it again (a finished case is skipped); the rerun's result replaces the
    failure in the case file and the table."""
    s = SweepSettings(n_theta=32, n_r=4, g_max_fraction=0.88)
    real = sweep.run_case

    def boom(case, settings, smooth=None, progress=None):
        if case.ab == 0.6:
            raise RuntimeError("injected failure")
        return real(case, settings, smooth, progress)

    monkeypatch.setattr(sweep, "run_case", boom)
    first = sweep.run_sweep([Case(0.6), Case(0.5)], s, tmp_path)
    assert [r["status"] for r in first] == ["failed", "converged"]
    monkeypatch.setattr(sweep, "run_case", real)
    again = sweep.run_sweep([Case(0.6), Case(0.5)], s, tmp_path)
    meta = json.loads((tmp_path / "sweep.json").read_text())
    assert meta["skipped"] == 1 and meta["batches"] == [["ab0.6000_gap0.0000"]]
    assert again[0]["complete"] and again[0]["g_end"] == pytest.approx(
        0.88 * theory.g_close(0.6), rel=1e-12)
    assert again[1] == first[1]
    rows = json.loads((tmp_path / "results.json").read_text())["cases"]
    assert [r["status"] for r in rows] == ["converged", "converged"]


def test_a_folder_of_other_settings_is_refused_naming_the_fields(tmp_path):
    """run_sweep into a folder whose sweep used other settings: ValueError naming each
    field that differs, old → new, before any case runs."""
    from jaxgrow.sweep_files import settings_conflicts

    (tmp_path / "sweep.json").write_text(json.dumps({"settings": TINY.as_dict()}))
    other = SweepSettings(n_theta=32, n_r=4, imperfection=0.02, seed=3)
    assert settings_conflicts(tmp_path, other) == ["imperfection: 0.01 → 0.02", "seed: 0 → 3"]
    assert settings_conflicts(tmp_path, TINY) == []
    with pytest.raises(ValueError, match=r"imperfection: 0.01 → 0.02; seed: 0 → 3"):
        sweep.run_sweep([Case(0.6)], other, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sweep.json"]


def test_a_range_count_beyond_the_limit_is_refused_before_it_is_made():
    with pytest.raises(ValueError, match="count in"):
        sweep.parse_range("0.5:0.9:1000000000000", "--ab")
    assert len(sweep.parse_range(f"0.5:0.9:{sweep.MAX_RANGE_COUNT}")) == sweep.MAX_RANGE_COUNT


@pytest.mark.slow
def test_smooth_stage_is_the_same_with_klu_and_pardiso(monkeypatch, smooth_pair):
    """The sweep's smooth stage with the linear solver chosen by JAXGROW_LINEAR_SOLVER (as for
    every model a sweep builds): KLU against the default run of the fixture."""
    from jaxgrow.solvers.backends import default_linear_solver

    # where KLU is the default, the dense backend is the second factorization
    other = "klu" if default_linear_solver()[0] != "klu" else "dense"
    cases, _, sq = smooth_pair
    monkeypatch.setenv("JAXGROW_LINEAR_SOLVER", other)
    again = sweep.smooth_stage(cases, TINY, "sequential")
    for c, a, b in zip(cases, sq, again):
        assert a["g"] == b["g"], c
        np.testing.assert_allclose(a["y"], b["y"], rtol=0, atol=1e-6)  # see the vmap test


def test_bisection_points_halve_each_boundary_interval_down_to_the_key_resolution():
    from jaxgrow.sweep_files import MIN_BISECTION_STEP, bisection_points, phase_boundaries

    rows = [{"ab": a, "gap": 0.0, "phase": p, "complete": c} for a, p, c in (
        (0.5, "crease", True), (0.6, "crease", True), (0.7, "crease-then-detach", True),
        (0.8, "detach", True), (0.8003, "detach", False), (0.8004, "crease", True))]
    b = phase_boundaries(rows)
    assert [x["between"] for x in b] == [[0.6, 0.7], [0.7, 0.8], [0.8, 0.8004]]
    # 0.8–0.8004 is above the limit (halved to 0.8002); an interval at the limit is not
    assert bisection_points(b) == [0.65, 0.75, 0.8002]
    narrow = [{"axis": "ab", "between": [0.8, 0.8 + MIN_BISECTION_STEP]}]
    assert bisection_points(narrow) == [] and bisection_points(b, "gap") == []
