"""The command line: reference values, bad input (exit 2, one line, nothing written), grow."""

import json
import os
import platform
import subprocess
import sys

import meshio
import numpy as np
import pytest

import jaxgrow
from jaxgrow import theory
from jaxgrow.cli import main
from jaxgrow.solvers.backends import default_linear_solver


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize(
    "g, a, stt, srr",
    [(1.05, 0.542586, -0.606417, -0.223415), (1.10, 0.474974, -1.412945, -0.594096),
     (1.15, 0.391918, -2.776988, -1.314431), (1.20, 0.280000, -6.461010, -3.348263)],
)
def test_theory_reproduces_model_table(capsys, g, a, stt, srr):
    code, out, _ = run(capsys, "theory", "--ab", "0.6", "--g", str(g), "--json")
    assert code == 0
    d = json.loads(out)
    assert abs(d["g_crease"] - 1.12509) < 1e-5 and abs(d["g_close"] - 1.25) < 1e-5
    assert abs(d["inner_radius"] - a) < 1e-5
    assert abs(d["sigma_tt_inner"] - stt) < 1e-5
    assert abs(d["sigma_rr_outer"] - srr) < 1e-5
    assert abs(d["stretch_ratio_inner"] - (g * 0.6 / a) ** 2) < 1e-4


@pytest.mark.parametrize("ab, gc, gclose", [(0.5, 1.08200, 1.15470), (0.7, 1.18331, 1.40028),
                                            (0.75, 1.21999, 1.51186), (0.8, 1.26323, 1.66667),
                                            (0.9, 1.37686, 2.29416)])
def test_theory_critical_values(capsys, ab, gc, gclose):
    d = json.loads(run(capsys, "theory", "--ab", str(ab), "--json")[1])
    assert abs(d["g_crease"] - gc) < 1e-5 and abs(d["g_close"] - gclose) < 1e-5
    assert d["g_contact"] == 1.0


def test_theory_with_gap(capsys):
    d = json.loads(run(capsys, "theory", "--ab", "0.6", "--gap", "0.8", "--json")[1])
    assert abs(d["g_contact"] - 1.32) < 1e-9
    assert abs(d["g_crease"] - 1.48512) < 1e-5
    assert abs(d["g_close"] - 1.65) < 1e-9
    d = json.loads(run(capsys, "theory", "--ab", "0.6", "--gap", "0.2", "--json")[1])
    assert abs(d["g_contact"] - 1.08) < 1e-9 and abs(d["g_crease"] - 1.21509) < 1e-5


GROW = ["grow", "--ab", "0.6", "--g-max", "1.05", "--steps", "5", "--n-theta", "48", "--n-r", "6"]


@pytest.mark.parametrize(
    "change, word",
    [
        (("--ab", "1.5"), "--ab"),
        (("--ab", "0"), "--ab"),
        (("--ab", "nan"), "--ab"),
        (("--gap", "-0.1"), "--gap"),
        (("--g-max", "1.0"), "--g-max"),
        (("--g-max", "1.3"), "--g-max"),  # beyond g_close = 1.25
        (("--g-max", "inf"), "--g-max"),
        (("--n-theta", "8"), "--n-theta"),
        (("--n-r", "1"), "--n-r"),
        (("--kappa", "1"), "--kappa"),
        (("--steps", "0"), "--steps"),
        (("--steps", "2.5"), "--steps"),
        (("--bogus", "3"), "--bogus"),
        (("--linear-solver", "umfpack"), "--linear-solver"),
    ],
)
def test_grow_bad_input(tmp_path, change, word):
    out = tmp_path / "run"
    argv = list(GROW)
    if change[0] in argv:
        argv[argv.index(change[0]) + 1] = change[1]
    else:
        argv += list(change)
    proc = subprocess.run([sys.executable, "-m", "jaxgrow", *argv, "--out", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert word in lines[0]
    assert not out.exists()


@pytest.mark.skipif(not (platform.machine() == "x86_64" and sys.platform == "linux"),
                    reason=f"no oneMKL for {platform.machine()} (the default install brings it "
                    "on x86-64 Linux, and conftest stops the session where it does not load)")
def grow_runs(capsys, tmp_path, option, values):
    """{value: summary.json} of the GROW run with ``option value`` for each value."""
    runs = {}
    for v in values:
        out = tmp_path / v
        code, _, _ = run(capsys, *GROW, option, v, "--quiet", "--out", str(out))
        assert code == 0
        runs[v] = json.loads((out / "summary.json").read_text())
    return runs


def test_grow_with_pardiso_matches_klu(tmp_path, capsys):
    runs = grow_runs(capsys, tmp_path, "--linear-solver", ("klu", "pardiso"))
    assert runs["pardiso"]["parameters"]["linear_solver"] == "pardiso"
    assert runs["klu"]["parameters"]["linear_solver"] == "klu"
    assert runs["klu"]["parameters"]["linear_solver_reason"] == "chosen by the caller"
    assert runs["klu"]["provenance"]["linear_solver"]["default"] == "pardiso"
    # PARDISO's factorization reports the inertia at every state: a stable smooth path
    assert runs["pardiso"]["hessian_negative"] == [0] * len(runs["pardiso"]["g"])
    assert "hessian_negative" not in runs["klu"]
    np.testing.assert_allclose(runs["pardiso"]["inner_radius"], runs["klu"]["inner_radius"],
                               rtol=1e-12)
    assert runs["pardiso"]["newton_iterations"] == runs["klu"]["newton_iterations"]


def test_theory_bad_g(capsys):
    code, _, err = run(capsys, "theory", "--ab", "0.6", "--g", "1.3")
    assert code == 2 and "--g" in err and "1.25" in err


def test_grow_writes_summary_and_vtu(tmp_path, capsys):
    out = tmp_path / "run"
    code, _, err = run(capsys, *GROW, "--out", str(out))
    assert code == 0
    assert "g=1.05000" in err  # progress on stderr
    s = json.loads((out / "summary.json").read_text())
    for key in ("g", "inner_radius", "outer_radius", "inner_radius_theory", "min_J",
                "newton_iterations", "status", "provenance", "parameters"):
        assert key in s
    assert s["status"] == "converged"
    # provenance names the commit the run came from (git's own answer) where there is one
    root = os.path.dirname(os.path.dirname(os.path.abspath(jaxgrow.__file__)))
    if os.path.exists(os.path.join(root, ".git")):
        head = subprocess.run(["git", "-C", root, "rev-parse", "HEAD"], capture_output=True,
                              text=True, check=True).stdout.strip()
        assert s["provenance"]["source"]["commit"] == head
    else:
        assert s["provenance"]["source"] is None
    assert len(s["g"]) == 6 and abs(s["g"][-1] - 1.05) < 1e-12
    rel = np.abs(np.array(s["inner_radius"]) / np.array(s["inner_radius_theory"]) - 1)
    assert rel.max() < 2e-3
    np.testing.assert_allclose(s["inner_radius_theory"], theory.inner_radius(np.array(s["g"]), 0.6))
    m = meshio.read(out / "final.vtu")
    for field in ("J", "von_mises", "sigma_tt", "sigma_rr"):
        assert field in m.cell_data
    # the VTU's J equals det F recomputed from its own points and displacement
    x = m.points[:, :2] + m.point_data["displacement"][:, :2]
    t = m.cells_dict["triangle"]
    def area(p):
        return 0.5 * ((p[t[:, 1], 0] - p[t[:, 0], 0]) * (p[t[:, 2], 1] - p[t[:, 0], 1])
                      - (p[t[:, 1], 1] - p[t[:, 0], 1]) * (p[t[:, 2], 0] - p[t[:, 0], 0]))
    np.testing.assert_allclose(m.cell_data["J"][0], area(x) / area(m.points[:, :2]), rtol=1e-10)
    # σθθ of the inner-most element layer matches the closed form at its radius (g = 1.05)
    ring0 = m.cell_data["layer"][0] == 0
    r0 = np.linalg.norm(x[t[ring0]].mean(axis=1), axis=1).mean()
    inner = m.cell_data["sigma_tt"][0][ring0].mean()
    assert abs(inner / theory.sigma_tt(r0, 1.05, 0.6) - 1) < 1e-2  # measured 3.9e-3
    assert not any(n.startswith(".tmp-") for n in os.listdir(out))


def test_module_entry_point_version():
    proc = subprocess.run([sys.executable, "-m", "jaxgrow", "--version"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.startswith("jaxgrow ")


def test_grow_self_contact_snapshots_and_imperfection(tmp_path, capsys):
    """Snapshots land exactly on the requested g, the PVD lists their VTUs, the summary
    carries events/phase and the imperfection, and the independent checker accepts the VTUs."""
    from jaxgrow.check import check_vtu

    out = tmp_path / "run"
    code, _, _ = run(capsys, "grow", "--ab", "0.6", "--g-max", "1.04", "--steps", "2",
                     "--n-theta", "48", "--n-r", "6", "--imperfection", "0.01", "--mode", "4",
                     "--self-contact", "--snapshots", "1.03,1.01", "--out", str(out), "--quiet")
    assert code == 0
    s = json.loads((out / "summary.json").read_text())
    assert 1.01 in s["g"] and 1.03 in s["g"] and abs(s["g"][-1] - 1.04) < 1e-12
    assert s["imperfection"] == {"amplitude": 0.01, "mode": 4, "seed": 0}
    assert s["events"] == {"crease": None, "crease_contact": None, "detach": None, "lumen_closed": None}
    assert s["phase"] == "none" and max(s["active_inner_contacts"]) == 0
    pvd = (out / "snapshots.pvd").read_text()
    for g in ("1.0100", "1.0300"):
        assert f'file="snapshot_g{g}.vtu"' in pvd
        assert (out / f"snapshot_g{g}.png").stat().st_size > 1000
        result, source = check_vtu(out / f"snapshot_g{g}.vtu")
        assert result.valid and source == "field data"
    # the inner surface carries the mode-4 imperfection: amplitude 0.01 h = 0.004 in R
    m = meshio.read(out / "final.vtu")
    R = np.linalg.norm(m.points[:48, :2], axis=1)
    assert abs((R.max() - R.min()) / 2 - 0.004) < 1e-9


@pytest.mark.parametrize("change, word", [(("--imperfection", "0.5"), "--imperfection"),
                                          (("--mode", "-1"), "--mode"),
                                          (("--snapshots", "1.2"), "--snapshots"),
                                          (("--snapshots", "a,b"), "--snapshots"),
                                          (("--stability", "2"), "--stability"),
                                          (("--arclength", "--ds", "0.5"), "--ds"),
                                          (("--arclength", "--snapshots", "1.02"), "--snapshots")])
def test_grow_bad_contact_options(tmp_path, capsys, change, word):
    out = tmp_path / "run"
    code, _, err = run(capsys, *GROW, *change, "--out", str(out))
    assert code == 2 and word in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_grow_arclength_summary(tmp_path, capsys):
    """--arclength: the summary carries s, dg/ds, the eigenvalue record; g reaches g_max along a
    fold-free path, and the points agree with the closed form as a Newton path does."""
    out = tmp_path / "arc"
    code, _, err = run(capsys, "grow", "--ab", "0.6", "--g-max", "1.05", "--n-theta", "48",
                       "--n-r", "6", "--arclength", "--ds", "0.02", "--stability", "2",
                       "--out", str(out))
    assert code == 0, err
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "converged" and s["g"][-1] >= 1.05 and s["folds"] == []
    assert np.all(np.diff(s["g"]) > 0) and np.all(np.diff(s["arclength"]) > 0)
    assert len(s["lowest_eigenvalues"]) == len(s["g"]) and all(n == 0 for n in s["n_negative"])
    rel = np.abs(np.array(s["inner_radius"]) / np.array(s["inner_radius_theory"]) - 1)
    assert rel.max() < 2e-3
    assert s["parameters"]["arclength"] is True and "tangent_g" in s["definitions"]


def test_stability_reports_a_failed_fe_solve_without_traceback(monkeypatch, capsys):
    import jaxgrow.stability as stab
    from jaxgrow.model import SolveFailed

    def failing(*a, **k):
        raise SolveFailed("axisymmetric solve at g=1.23000 failed: line search")

    monkeypatch.setattr(stab, "stability_report", failing)
    assert main(["stability", "--ab", "0.6", "--json"]) == 1
    err = capsys.readouterr().err
    assert "FE analysis failed" in err and "g=1.23000" in err and "Traceback" not in err


@pytest.mark.parametrize("jobs", ["3", "0", "1.5"])
def test_paper_bad_jobs(tmp_path, capsys, jobs):
    out = tmp_path / "paper"
    try:
        code, _, err = run(capsys, "paper", "--quick", "--jobs", jobs, "--out", str(out))
    except SystemExit as exc:  # argparse's own type check (not an integer)
        code, err = exc.code, capsys.readouterr().err
    assert code == 2 and "--jobs" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_xla_cache_folder_choice(tmp_path):
    from jaxgrow.cli.common import xla_cache_dir

    home = os.path.expanduser("~")
    assert xla_cache_dir({}) == os.path.join(home, ".cache", "jaxgrow", "xla")
    assert xla_cache_dir({"XDG_CACHE_HOME": "/x"}) == "/x/jaxgrow/xla"
    assert xla_cache_dir({"JAXGROW_XLA_CACHE": str(tmp_path)}) == str(tmp_path)
    assert xla_cache_dir({"JAXGROW_XLA_CACHE": "off"}) is None
    assert xla_cache_dir({"JAXGROW_XLA_CACHE": "off", "JAX_COMPILATION_CACHE_DIR": "/j"}) == "/j"


def test_xla_cache_leaves_jax_own_settings_alone(tmp_path):
    """With JAX_COMPILATION_CACHE_DIR set, JAX has read its cache settings (thresholds too)
    from the environment; the CLI must not override them. Without it, the CLI sets its own."""
    from jaxgrow.cli.common import enable_xla_cache as _enable_xla_cache

    class FakeJax:
        def __init__(self):
            self.updates = {}
            self.config = self

        def update(self, key, value):
            self.updates[key] = value

    j = FakeJax()
    env = {"JAX_COMPILATION_CACHE_DIR": str(tmp_path / "j"),
           "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "5"}
    assert _enable_xla_cache(j, env) == str(tmp_path / "j") and j.updates == {}
    j = FakeJax()
    assert _enable_xla_cache(j, {"JAXGROW_XLA_CACHE": str(tmp_path / "c")}) == str(tmp_path / "c")
    assert j.updates["jax_compilation_cache_dir"] == str(tmp_path / "c")
    assert j.updates["jax_persistent_cache_min_compile_time_secs"] == 0.0
    assert (tmp_path / "c").is_dir()
    assert _enable_xla_cache(FakeJax(), {"JAXGROW_XLA_CACHE": "off"}) is None


def test_cached_programs_give_the_same_numbers(tmp_path):
    """A run compiled afresh and the same run from the on-disk cache agree bit for bit; with the
    default linear solver the second run compiles nothing new (every program of the first,
    the solver's included, was cached: the entries do not change)."""
    cache = tmp_path / "cache"
    env = {k: v for k, v in os.environ.items() if not k.startswith("JAX_")}
    env["JAXGROW_XLA_CACHE"] = str(cache)
    runs = []
    for i in range(2):
        out = tmp_path / f"run{i}"
        proc = subprocess.run([sys.executable, "-m", "jaxgrow", "grow", "--ab", "0.6", "--g-max",
                               "1.03", "--n-theta", "32", "--n-r", "4", "--quiet", "--out",
                               str(out)], capture_output=True, text=True, timeout=300, env=env)
        assert proc.returncode == 0, proc.stderr
        runs.append(json.loads((out / "summary.json").read_text()))
        entries = sorted(p.name for p in cache.iterdir())
        if i == 0:
            assert len(entries) > 10  # the first run filled the cache
            first = entries
    assert entries == first
    assert runs[0]["parameters"]["linear_solver"] == default_linear_solver()[0]
    assert runs[0]["inner_radius"] == runs[1]["inner_radius"]
    assert runs[0]["newton_iterations"] == runs[1]["newton_iterations"]
    assert abs(runs[1]["inner_radius"][-1] / runs[1]["inner_radius_theory"][-1] - 1) < 1e-3


def test_figures_jobs_must_be_1_or_2(tmp_path):
    out = tmp_path / "figs"
    proc = subprocess.run([sys.executable, "-m", "jaxgrow", "figures", "evolution", "--jobs", "3",
                           "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--jobs" in lines[0], proc.stderr
    assert not out.exists()


@pytest.mark.slow  # ~60 s: two self-contact runs
def test_grow_with_an_imperfection_has_self_contact_unless_told_not_to(tmp_path, capsys):
    """--imperfection turns self-contact on (events and phase in the summary); --no-self-contact
    turns it off; --rate records each state's time t/τ = (g − 1)/R."""
    base = ["grow", "--ab", "0.6", "--g-max", "1.02", "--steps", "2", "--n-theta", "32",
            "--n-r", "4", "--imperfection", "0.01", "--quiet"]
    code, _, _ = run(capsys, *base, "--rate", "0.05", "--out", str(tmp_path / "on"))
    assert code == 0
    s = json.loads((tmp_path / "on" / "summary.json").read_text())
    assert s["self_contact"] is True and s["phase"] == "none"
    assert s["parameters"]["rate"] == 0.05 and s["parameters"]["inertia"] is False
    np.testing.assert_allclose(s["time"], (np.asarray(s["g"]) - 1.0) / 0.05, atol=1e-12)
    code, _, _ = run(capsys, *base, "--no-self-contact", "--out", str(tmp_path / "off"))
    assert code == 0
    s = json.loads((tmp_path / "off" / "summary.json").read_text())
    assert s["self_contact"] is False and "phase" not in s and "time" not in s


def test_grow_with_the_quad_volumetric_term(tmp_path, capsys):
    """--volumetric quad is recorded and its wall-supported path follows the closed form as
    closely as the default (the same inner radius to 1e-3; both within 2e-3 of theory)."""
    runs = grow_runs(capsys, tmp_path, "--volumetric", ("element", "quad"))
    for vol in runs:
        assert runs[vol]["parameters"]["volumetric"] == vol
        a, theory_a = (np.asarray(runs[vol][k]) for k in ("inner_radius", "inner_radius_theory"))
        assert np.max(np.abs(a / theory_a - 1)) < 2e-3
    np.testing.assert_allclose(runs["quad"]["inner_radius"], runs["element"]["inner_radius"],
                               rtol=1e-3)
    assert runs["quad"]["inner_radius"] != runs["element"]["inner_radius"]  # another model
