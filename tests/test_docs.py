"""The README and the documentation site: their examples run and print what they claim, the
site builds in strict mode with an API reference of every public name, the README's
validation table is the committed result files' numbers, and the set-up commands are CI's."""

import contextlib
import io
import json
import os
import pathlib
import re
import shlex
import statistics
import subprocess
import sys

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).parent.parent
README = ROOT / "README.md"
DOCS = ROOT / "docs"


def pages():
    """README.md and every Markdown page of docs/ (the notebooks are executed elsewhere)."""
    found = [README] + sorted(p for p in DOCS.rglob("*.md") if "notebooks" not in p.parts)
    return [p for p in found if p.is_file()]


def blocks(page, lang):
    return re.findall(rf"```{lang}\n(.*?)```", page.read_text(), flags=re.S)


def run_blocks(page):
    """Run a page's Python blocks in order in one namespace (later blocks may use names from
    earlier ones, as a reader would); returns (namespace, stdout)."""
    ns, out = {}, io.StringIO()
    with contextlib.redirect_stdout(out):
        for block in blocks(page, "python"):
            exec(compile(block, str(page), "exec"), ns)
    return ns, out.getvalue()


def block_commands(block):
    """The argv (after ``jaxgrow``) of every jaxgrow command in a shell block: comments and
    line continuations removed, the last command of an ``&&`` chain, a ``.venv/bin/`` or
    ``python -m`` prefix dropped."""
    found = []
    for line in block.replace("\\\n", " ").splitlines():
        cmd = line.split("#")[0].strip().split("&& ")[-1].strip()
        for prefix in (".venv/bin/", "python -m "):
            cmd = cmd.removeprefix(prefix)
        if cmd.startswith("jaxgrow "):
            found.append(shlex.split(cmd)[1:])
    return found


# ---------------------------------------------------------------- the README's tour


def test_readme_examples_run_and_agree_with_the_closed_forms():
    ns, out = run_blocks(README)
    lines = out.splitlines()
    status, a_fe, a_exact = lines[0].split()
    assert status == "converged"
    assert abs(float(a_fe) / float(a_exact) - 1) < 3e-4  # 64×8 at g = 1.1: measured 1.5e-5
    events, phase = ns["events"], ns["phase"]
    # the 32×4 tube with a 1 % imperfection creases, then the flanks fold; it stays on the wall
    assert phase == "crease" and 1.15 < events["crease"] < 1.22 and events["detach"] is None
    assert (np.asarray(ns["states"].status) == 0).all()
    rev, exact = (float(x) for x in lines[-1].split())
    assert abs(rev / exact - 1) < 2e-3  # measured 5e-4 on 64×8 (discretisation error)


def test_readme_cli_tour_runs(tmp_path):
    """Every command of the README's command-line tour, run as written, in a fresh folder."""
    tour = [b for b in blocks(README, "sh") if "jaxgrow theory" in b]
    assert len(tour) == 1
    lines = [ln for ln in tour[0].splitlines() if ln.split("#")[0].strip()]
    cmds = block_commands(tour[0])
    assert len(cmds) == len(lines) >= 3  # every line of the tour is a jaxgrow command
    exe = pathlib.Path(sys.executable).parent / "jaxgrow"
    for argv in cmds:
        r = subprocess.run([str(exe), *argv], cwd=tmp_path, capture_output=True, text=True,
                           timeout=600)
        assert r.returncode == 0, (argv, r.stderr[-2000:])
        if argv[0] == "theory":
            out = json.loads(r.stdout)
            assert abs(out["g_close"] - 1.25) < 1e-12  # 1/√(1 − 0.6²)
        elif argv[0] == "stability":  # modes 1–16 hold the minimum over 1–80 (validation.json)
            out = json.loads(r.stdout)
            ref = json.loads((ROOT / "benchmarks/results/validation.json").read_text())
            assert out["mode_ode"] == ref["wrinkling"]["mode_ode"]
            assert abs(out["g_w_ode"] - ref["wrinkling"]["g_w_ode"]) < 1e-12
    summary = json.loads((tmp_path / "runs/ab06/summary.json").read_text())
    assert summary["status"] == "converged"


def test_every_command_line_in_the_docs_parses():
    """Each ``jaxgrow ...`` line of a shell block (README and docs) is accepted by the parser:
    no example names an option or a subcommand that does not exist. (The long runs among them,
    paper and the evolution figures, run in the slow and longrun tiers.)"""
    from jaxgrow.cli import build_parser

    parser = build_parser()
    n = 0
    for page in pages():
        for block in blocks(page, "sh"):
            for argv in block_commands(block):
                if "--help" in argv:
                    continue
                try:
                    parser.parse_args(argv)
                except SystemExit as e:  # argparse exits 2 on an unknown option
                    raise AssertionError(f"{page.name}: {argv!r} does not parse") from e
                n += 1
    assert n >= 15


# ---------------------------------------------------------------- the guide's command lines

#: the guide's long commands (minutes to an hour), and the test file and call by which the
#: suite runs each of them on coarser meshes or fewer cases
LONG_RUNS = {
    ("figures", "evolution"): ("test_paper.py", "evolution_figures("),
    ("phase",): ("test_cli_paths.py", 'main(["phase"'),
    ("gap",): ("test_cli_paths.py", 'main(["gap"'),
    ("paper",): ("test_paper_verdicts.py", 'main(["paper", "--quick"'),
}


def guide_commands():
    """(page, argv) of every ``jaxgrow`` / ``python -m jaxgrow`` line in the shell blocks of
    the docs pages (the README's are run by test_readme_cli_tour_runs)."""
    return [(page.name, argv) for page in pages() if page != README
            for block in blocks(page, "sh") for argv in block_commands(block)]


def _long_run(argv):
    return next((v for k, v in LONG_RUNS.items() if tuple(argv[:len(k)]) == k), None)


def test_the_guides_long_commands_are_run_by_the_suite():
    longs = [(page, argv) for page, argv in guide_commands() if _long_run(argv)]
    assert len(longs) >= 4
    for page, argv in longs:
        file, call = _long_run(argv)
        assert call in (ROOT / "tests" / file).read_text(), (page, argv, file, call)


@pytest.mark.slow
def test_the_guides_quick_commands_run_as_written(tmp_path):
    exe = pathlib.Path(sys.executable).parent / "jaxgrow"
    quick = [(page, argv) for page, argv in guide_commands() if not _long_run(argv)]
    assert len(quick) >= 4
    for page, argv in quick:
        if "--out" in argv:  # the long runs' progress is not what this test reads
            argv = [*argv, "--quiet"]
        r = subprocess.run([str(exe), *argv], cwd=tmp_path, capture_output=True, text=True,
                           timeout=900)
        assert r.returncode == 0, (page, argv, r.stderr[-2000:])
    # what they claim: the default-mesh path follows the closed form, the gap run too
    for run in ("ab06", "gap05"):
        s = json.loads((tmp_path / "runs" / run / "summary.json").read_text())
        a, exact = np.array(s["inner_radius"]), np.array(s["inner_radius_theory"])
        assert s["status"] == "converged" and np.max(np.abs(a / exact - 1)) < 1e-3, run
    assert (tmp_path / "figures" / "figures_base.json").exists()


# ---------------------------------------------------------------- the documentation pages

SLOW_PAGES = {"inverse.md", "stability.md"}  # a fit (~1 min); an arc-length run to a fold


def docs_pages_with_examples():
    return [p for p in pages() if p != README and blocks(p, "python")]


def page_param(p):
    marks = [pytest.mark.slow] if p.name in SLOW_PAGES else []
    return pytest.param(p, id=str(p.relative_to(DOCS)), marks=marks)


@pytest.mark.parametrize("page", [page_param(p) for p in docs_pages_with_examples()])
def test_docs_page_examples_run(page):
    ns, out = run_blocks(page)
    name = page.name
    if name == "python.md":
        status, a_fe, a_exact = out.split()[:3]
        assert status == "converged" and abs(float(a_fe) / float(a_exact) - 1) < 1e-3
        assert (np.asarray(ns["states"].status) == 0).all()
    elif name == "self-contact.md":
        crease, phase = out.split()[:2]
        assert phase == "crease" and 1.15 < float(crease) < 1.22
        assert ns["angles"].min() < 90.0  # the fold the crease event is defined by
    elif name == "solvers.md":
        from jaxgrow.solvers.backends import default_linear_solver

        backend = default_linear_solver()[0]
        line = [s for s in out.splitlines() if s.startswith(f"{backend.upper()}:")][0]
        a_fe, a_exact = (float(x) for x in line.split()[1:])
        assert abs(a_fe / a_exact - 1) < 3e-3
        if backend == "pardiso":  # a stable smooth path: no negative eigenvalue
            assert ns["path"].extra["hessian_negative"] == [0] * 6
    elif name == "stability.md":
        (fold,) = ns["path"].folds
        assert abs(fold["g"] - 1.92847) < 1e-4 and fold["kind"] == "max"  # pin: the guide's value
    elif name == "layers.md":
        status, a_fe, a_exact = out.split()[:3]
        assert status == "converged" and abs(float(a_fe) / float(a_exact) - 1) < 3e-3
    elif name == "inverse.md":
        res, truth = ns["res"], ns["truth"]
        for key, t in truth.items():  # the example's own claim: within 2σ of the truth
            assert abs(res.value[key] - t) < 2 * res.sigma[key], key
    else:
        raise AssertionError(f"{page}: an example page without a check of what it prints")


# ---------------------------------------------------------------- the site


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    exe = pathlib.Path(sys.executable).parent / "mkdocs"
    r = subprocess.run([str(exe), "build", "--strict", "-f", str(ROOT / "mkdocs.yml"),
                        "-d", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=600,
                       env={**os.environ, "NO_COLOR": "1"})
    assert r.returncode == 0, r.stderr[-4000:]
    return out


def test_docs_build_in_strict_mode(site):
    """Broken links, missing anchors and unresolvable references fail the build (strict)."""
    html = (site / "guide" / "model" / "index.html").read_text()
    assert "neo-Hookean" in html
    for nb in ("quickstart", "bifurcation", "inverse_growth", "phase_diagram"):
        assert (site / "notebooks" / nb / "index.html").exists(), nb


def test_api_reference_covers_every_public_name(site):
    import importlib

    ids = set()
    for f in (site / "api").rglob("index.html"):
        ids |= set(re.findall(r'id="(jaxgrow[\w.]*)"', f.read_text()))
    missing = []
    for pkg in ("jaxgrow", "jaxgrow.cli", "jaxgrow.drivers", "jaxgrow.solvers", "jaxgrow.tube"):
        for name in importlib.import_module(pkg).__all__:
            if pkg == "jaxgrow" and name == "theory":
                ok = "jaxgrow.theory" in ids
            else:
                ok = f"{pkg}.{name}" in ids
            if not ok:
                missing.append(f"{pkg}.{name}")
    assert not missing, missing


# ---------------------------------------------------------------- what the pages say

HASH = re.compile(r"\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,40}\b")
DATE = re.compile(r"\b20\d\d-\d\d-\d\d\b")


def test_user_pages_carry_no_commit_hashes_or_dated_logs():
    """Run logs with commit hashes and dates belong in docs/notes and benchmarks/results."""
    for page in pages():
        if "notes" in page.parts:
            continue
        text = page.read_text()
        assert not HASH.findall(text), (page.name, HASH.findall(text)[:5])
        assert not DATE.findall(text), (page.name, DATE.findall(text)[:5])
    assert README.stat().st_size <= 20_000


def _lookup(obj, key):
    for part in key.split("/"):
        obj = obj[int(part)] if isinstance(obj, list) else obj[part]
    return obj


def _number(cell):
    """The first number in a table cell and its last shown decimal place (e.g. '1.4e-4' ->
    (1.4e-4, 1e-5); '+2.8 %' -> (2.8, 0.1); '13.5×' -> (13.5, 0.1))."""
    m = re.search(r"[-+−]?\d+(?:\.(\d+))?(?:e([-+−]?\d+))?", cell)
    text = m.group(0).replace("−", "-")
    decimals = len(m.group(1) or "")
    exp = int(m.group(2).replace("−", "-")) if m.group(2) else 0
    return float(text), 10.0 ** (exp - decimals)


VALIDATION_HEADER = "| check | value | reference | command → file |"


def validation_rows(page):
    """The rows of every validation table of a page (tables with :data:`VALIDATION_HEADER`)."""
    rows, inside = [], False
    for line in page.read_text().splitlines():
        if line.strip() == VALIDATION_HEADER:
            inside = True
        elif inside and line.startswith("|"):
            if "---" not in line:
                rows.append(line)
        else:
            inside = False
    return rows


def test_validation_tables_are_read_from_the_result_files():
    """Every row of a validation table (the README's, the model page's) names a committed
    result file and a key in it; the number shown is that value, rounded as shown ('%' rows:
    the value × 100)."""
    tables = {p.name: validation_rows(p) for p in pages()}
    assert len(tables["README.md"]) >= 8 and tables["model.md"] == tables["README.md"]
    for page, rows in tables.items():
        for row in rows:
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", row.strip().strip("|"))]
            file, key = re.findall(r"`([^`]+)`", cells[-1])[-2:]
            path = ROOT / "benchmarks" / "results" / file
            assert path.exists(), (page, row, path)
            value = float(_lookup(json.loads(path.read_text()), key))
            shown, place = _number(cells[1])
            if "%" in cells[1]:
                value *= 100
            assert abs(abs(shown) - abs(value)) <= 0.51 * place, (page, row, value)


def test_readme_has_two_setup_commands_matching_ci():
    """The README's test command is what .ci/run runs: its venv and install steps, each a
    line of its own (so that a failed install stops CI), and pytest with the same arguments
    as the default tier."""
    text = README.read_text()
    sh = blocks(README, "sh")
    setup = [b.strip() for b in sh[:2]]
    assert setup[0].startswith("python3 -m venv .venv") and "jaxgrow paper --quick" in setup[0]
    ci = (ROOT / ".ci" / "run").read_text()
    venv, install, test = setup[1].split(" && ")
    lines = [ln.strip() for ln in ci.splitlines()]
    assert venv in lines
    assert any(ln.endswith(install) and "&&" not in ln for ln in lines)
    assert test.startswith(".venv/bin/python -m pytest") and ".venv/bin/python -m pytest" in ci
    args = test.removeprefix(".venv/bin/python -m pytest").strip()
    assert re.search(rf"^run_tier default \d+ {re.escape(args)}$", ci, flags=re.M)
    assert text.count("```sh\npython3 -m venv") == 2


def _sliding_results():
    return json.loads((ROOT / "benchmarks" / "results" / "elastic_confinement.json")
                      .read_text())


def _signed(v, digits=1, percent=False):
    """v with its sign as the docs write it: +1.2 %, −3.4e-4."""
    if percent:
        return f"{100 * v:+.{digits}f} %".replace("-", "−")
    m, x = f"{v:+.{digits}e}".split("e")
    return f"{m.replace('-', '−')}e{int(x)}"


def test_the_layers_guide_sliding_tables_are_the_committed_results():
    """The layers guide's tables of the sliding confinement's axisymmetric lumen against the
    closed form and the rigid wall's FE (elastic_confinement.json, axisymmetric), and of the
    forward runs' events (events) are the committed runs', every state of which passed the
    checker; so are the crease g in fine steps (crease_fine) and the rigid wall's forward
    detach on three meshes (events, detach_fine)."""
    text = " ".join((DOCS / "guide" / "layers.md").read_text().split())
    data = _sliding_results()
    by = {}
    for r in data["axisymmetric"]:
        assert r["status"] == "converged"
        by.setdefault((r["mu_confinement"], r["layers"] is not None), {})[tuple(r["mesh"])] = r
    rows = []
    for (mu, layered), m in sorted(by.items()):
        coarse, fine = m[(64, 8)], m[(128, 16)]
        rigid = (f"{_signed(coarse['relative_to_rigid_fe'], 2, True)}, "
                 f"{_signed(fine['relative_to_rigid_fe'], 2, True)}") if mu == 1e4 else ""
        rows.append(f"| {'10⁴' if mu == 1e4 else f'{mu:g}'} | "
                    f"{'T = 0.2, M = 10' if layered else 'one material'} | "
                    f"{_signed(coarse['relative_error'])} | {_signed(fine['relative_error'])} | "
                    f"{rigid} |")
    f = lambda v: "none" if v is None else f"{v:.2f}"  # noqa: E731
    for mu in (None, 1e4, 10.0, 1.0):
        runs = {r["ab"]: r for r in data["events"] if r["mu_confinement"] == mu}
        assert all(r["status"] == "converged" and not r["invalid_states"] for r in runs.values())
        a, b = runs[0.6]["events"], runs[0.9]["events"]
        thick = f"{f(a['crease'])}, {f(a['crease_contact'])}" if a["crease"] else "none to 1.25"
        thin = f"{f(b['detach'])}, {f(b['crease'])}" if b["detach"] else "none to 2.0"
        name = "rigid wall" if mu is None else \
            f"sliding, μ_c/μ = {'10⁴' if mu == 1e4 else f'{mu:g}'}"
        rows.append(f"| {name} | {thick} | {thin} | {runs[0.6]['phase']}; {runs[0.9]['phase']} |")
    missing = [row for row in rows if " ".join(row.split()) not in text]
    assert not missing, missing
    crease = {r["kind"]: r["events"]["crease"] for r in data["crease_fine"]}
    assert not any(r["invalid_states"] for r in data["crease_fine"])
    g = lambda v: f"{round(v, 4):g}"  # noqa: E731
    assert (f"the crease comes at g = {g(crease['elastic'])} against the rigid wall's "
            f"{g(crease['rigid'])} ({_signed(crease['elastic'] / crease['rigid'] - 1, 2, True)}")\
        in text
    beat = [r for r in data["axisymmetric_plus2"]
            if r["mesh"] == [64, 8] and r["layers"] and r["mu_confinement"] == 1e4][0]
    assert (f"inner radius {_signed(beat['relative_error'], 1, True)} from the closed form; "
            "`axisymmetric_plus2`") in text
    fine = {r["mesh"][0]: r["events"]["detach"] for r in data["detach_fine"]}
    assert all(r["kind"] == "rigid" for r in data["detach_fine"])
    coarse = [r for r in data["events"] if r["mu_confinement"] is None and r["ab"] == 0.9][0]
    assert (f"{coarse['events']['detach']:.2f} on 64×4, {fine[128]:.2f} on 128×4, "
            f"{fine[256]:.2f} on 256×4") in text


def test_the_layers_guide_detach_seeds_are_the_committed_results():
    """Each row of the layers guide's table of the thin tube's detach over imperfection seeds
    is the committed runs' (benchmarks/results/elastic_confinement.json, detach_seeds,
    detach_seeds_same and detach_seeds_plus2): the rigid wall's, and the stiff gel's of twice
    the tube's cells around (the default), of the tube's count and of two cells more, for one
    imperfection side by side; and so are the stated medians."""
    text = " ".join((DOCS / "guide" / "layers.md").read_text().split())
    data = _sliding_results()
    f = lambda v: "none" if v is None else f"{v:.2f}"  # noqa: E731
    cell = lambda r: f"{f(r['events']['detach'])}, {f(r['events']['crease'])}, {r['phase']}"  # noqa: E731
    count = lambda r: r.get("confinement_n_theta") or 64 + r["confinement_extra_cells"]  # noqa: E731
    rigid = [r for r in data["detach_seeds"] if r["kind"] == "rigid"]
    cols = [rigid] + [[r for r in data[k] if r["kind"] == "elastic"]
                      for k in ("detach_seeds", "detach_seeds_same", "detach_seeds_plus2")]
    assert [len(c) for c in cols] == [6] * 4
    assert [{count(r) for r in c} for c in cols[1:]] == [{128}, {64}, {66}]
    rows = []
    for rs in zip(*cols):
        assert len({(r["seed"], r["amplitude"]) for r in rs}) == 1
        assert not any(r["invalid_states"] for r in rs)
        a = rs[0]
        label = f"{a['seed']}" if a["amplitude"] == 0.01 else \
            f"{a['seed']}, amplitude × (1 + 10⁻¹²)"
        rows.append(f"| {label} | " + " | ".join(cell(r) for r in rs) + " |")
    missing = [row for row in rows if row not in text]
    assert not missing, missing
    median = [statistics.median(r["events"]["detach"] for r in rs if r["amplitude"] == 0.01)
              for rs in cols]
    pct = lambda m: f"{100 * (m / median[0] - 1):+.1f} %".replace("-", "−")  # noqa: E731
    assert (f"the median detach g is {median[0]:.2f} in the rigid wall, {median[1]:.2f} "
            f"({pct(median[1])}) in the stiff gel of twice the tube's cells around, "
            f"{median[2]:.2f} ({pct(median[2])}) in the one of the tube's count and "
            f"{median[3]:.2f} ({pct(median[3])}) in the one of two cells more") in text
    paired = []  # seed by seed against the rigid wall: mean and standard error, in %
    for rs in cols[1:]:
        x = [100 * (b["events"]["detach"] / a["events"]["detach"] - 1)
             for a, b in zip(cols[0], rs) if a["amplitude"] == 0.01]
        paired.append(f"{statistics.mean(x):+.1f} ± {statistics.stdev(x) / 5 ** 0.5:.1f} %"
                      .replace("-", "−"))
    assert (f"the gel of the tube's count detaches {paired[1]} later" in text
            and f"the gel of two cells more {paired[2]}, and the default {paired[0]}:" in text)
    assert f"a forward run's detach, seed by seed, to {paired[0].replace(' ±', ' % ±')}" in text


def test_the_layers_guide_gear_table_is_the_committed_results():
    """The layers guide's table of the tube turned inside its confinement (elastic_confinement
    .json, gear): per mesh and count the energies at the three turns, their largest relative
    change and the lumen against the closed form; and each stated change."""
    text = " ".join((DOCS / "guide" / "layers.md").read_text().split())
    groups = {}
    for r in _sliding_results()["gear"]:
        assert r["status"] == "converged" and r["valid"]
        groups.setdefault((tuple(r["mesh"]), r["confinement_n_theta"]), []).append(r)
    assert len(groups) == 6  # 64×4 and 128×4; the tube's count, two more, twice
    for (mesh, count), rs in groups.items():
        rs = sorted(rs, key=lambda r: r["turn_cells"])
        e = [r["energy"] for r in rs]
        change = 100 * (max(e) - min(e)) / min(e)
        m, x = f"{rs[0]['inner_radius'] / rs[0]['inner_radius_theory'] - 1:+.1e}".split("e")
        row = (f"| {mesh[0]}×{mesh[1]} | {count} | {', '.join(f'{v:.6f}' for v in e)} | "
               f"{change:.2g} % | {m.replace('-', '−')}e{int(x)} |")
        assert row in text, row
        assert f"{change:.2g} %" in text


def test_the_layers_guide_detached_branch_onsets_are_the_committed_results():
    """Each row of the layers guide's table of the detached branch's fold and Maxwell g, in
    the rigid wall and in the sliding confinement (elastic_confinement.json, detach_onset,
    detach_onset_same and detach_onset_plus2: twice the tube's cells around, the default, the
    tube's count and two more), with the gel's Maxwell g against the rigid wall's on the same mesh;
    every start state passes the checker, and the stated bound holds."""
    text = " ".join((DOCS / "guide" / "layers.md").read_text().split())
    data = _sliding_results()
    rigid, rows, offsets = {}, [], []
    for more, runs in (("", data["detach_onset"]), (", the tube's count",
                                                    data["detach_onset_same"]),
                       (", two cells more", data["detach_onset_plus2"])):
        for r in runs:
            mesh = "×".join(str(v) for v in r["mesh"])
            assert r["start_state_valid"], (mesh, r["kind"])
            if r["kind"] == "rigid":
                rigid.setdefault(mesh, r["g_maxwell"])
                assert rigid[mesh] == r["g_maxwell"]
                if not more:
                    rows.append(f"| {mesh} | rigid wall | {r['g_fold']:.4f} | "
                                f"{r['g_maxwell']:.4f} | |")
                continue
            mu = "10⁴" if r["mu_confinement"] == 1e4 else "10²"
            label = f"sliding, μ_c/μ = {mu}{more}"
            label += ", barrier reach d̂_s / 4" if r["contact_dhat_rel"] == 2.5e-3 else ""
            if r["g_fold"] is None:
                fold = "none reported"
                assert r["wall_lift_last_point"] < 1e-3  # back on the confinement at g = 1
            else:
                fold = f"branch lost below {r['g_fold']:.4f}"
            if r["g_maxwell"] is None:
                rows.append(f"| {mesh} | {label} | {fold} | – | no Maxwell point |")
                de = float(r["message"].split(" to ")[-1].rstrip(")"))
                assert de < 0 and f"ΔE is still {de:.3f}".replace("-", "−") in text
                continue
            off = 100 * (r["g_maxwell"] / rigid[mesh] - 1)
            offsets.append(abs(off))
            rows.append(f"| {mesh} | {label} | {fold} | {r['g_maxwell']:.4f} | "
                        + f"{off:+.2f} % |".replace("-", "−"))
    missing = [row for row in rows if row not in text]
    assert not missing, missing
    stated = float(text.split("Maxwell g lies within ")[1].split(" %")[0])
    assert max(offsets) <= stated < 0.5

    def sup10(v):
        m, e = f"{v:.1e}".split("e")
        return f"{m}·10" + str(int(e)).translate(str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹"))

    lifts = [r["wall_lift_last_point"] for rows in (data["detach_onset"],
                                                    data["detach_onset_same"],
                                                    data["detach_onset_plus2"])
             for r in rows if r["kind"] == "elastic" and r["g_fold"] is None]
    assert max(lifts) < 1e-3 and f"{sup10(min(lifts))}–{sup10(max(lifts))} B" in text
    shapes = data["detach_shapes_same"]
    back = {k: max(r["g"] for r in shapes if r["kind"] == k and r["max_wall_gap"] < 1e-3)
            for k in ("elastic", "rigid")}
    assert (f"lobe is back on the confinement at g = {back['elastic']:g} and the rigid "
            f"wall's at {back['rigid']:g}") in text
    ratio = [r["tangential_ratio"] for r in shapes
             if r["kind"] == "elastic" and r["max_wall_gap"] >= 1e-3]
    assert max(ratio) < np.tan(np.pi / 64)
    assert f"{100 * min(ratio):.1f}–{100 * max(ratio):.1f} % of its push along it" in text


def test_the_layers_guide_diagrams_are_the_committed_results():
    """Each row of the layers guide's parameter-diagram tables is the committed results'
    (benchmarks/results/phase_layers_ab0.7, phase_layers_levels_ab0.7, phase_gel_ab0.6,
    phase_gel_levels_ab0.6)."""
    text = (DOCS / "guide" / "layers.md").read_text()
    res = ROOT / "benchmarks" / "results"
    f = lambda v, d=2: "–" if v is None else f"{v:.{d}f}"  # noqa: E731
    fm = lambda r: "–" if r["folds"] is None else f"{r['folds']}, {r['fold_mode']}"  # noqa: E731
    rows = []
    for r in json.loads((res / "phase_layers_ab0.7" / "results.json").read_text())["cases"]:
        flat = (r["flat_minimum"] or "–").replace("-", "–")
        rows.append(f"| {r['thickness']:g} | {r['mu_ratio']:g} | {r['phase'] or 'no answer'} | "
                    f"{f(r['g_wrinkle'])} | {f(r['g_crease'])} | {f(r['g_detach'])} | "
                    f"{f(r['g_w_1d'], 4)} ({r['mode_1d']}) | {flat} | {fm(r)} |")
    for r in json.loads((res / "phase_gel_ab0.6" / "results.json").read_text())["cases"]:
        rows.append(f"| {r['mu_confinement']:g} | {r['phase'] or 'no answer'} | "
                    f"{f(r['g_wrinkle'])} | {f(r['g_crease'])} | {f(r['g_detach'])} | {fm(r)} | "
                    f"{f(r['g_end'])} |")
    for path in sorted((res / "phase_layers_levels_ab0.7" / "cases").glob("*.json")):
        r = json.loads(path.read_text())
        lin, fl = r["linear"], r["linear"]["flat_minimum"]
        flat = f"{fl[0]}" if len(fl) == 1 else f"{fl[0]}–{fl[-1]}"
        cells = [f"{lv['phase']}, {f(lv['events']['wrinkle'])}, {lv['folds']}"
                 for lv in r["levels"]]
        rows.append(f"| {r['case']['thickness']:g} | {r['case']['mu_ratio']:g} | "
                    f"{lin['g_w_1d']:.4f} ({lin['mode_1d']}; {flat}) | {cells[0]} | {cells[1]} | "
                    f"{'yes' if r['converged'] else 'no'} |")
    for path in sorted((res / "phase_gel_levels_ab0.6" / "cases").glob("*.json")):
        r = json.loads(path.read_text())
        cells = [f"{lv['phase']}, {f(lv['events']['wrinkle'])}, {f(lv['events']['crease'])}"
                 for lv in r["levels"]]
        rows.append(f"| {r['case']['mu_confinement']:g} | {cells[0]} | {cells[1]} | "
                    f"{'yes' if r['converged'] else 'no'} |")
    assert len(rows) == 12 + 5 + 4 + 4
    missing = [row for row in rows if row not in text]
    assert not missing, missing


def _bonded_wrinkling_rows(rows):
    """The layers guide's table rows of benchmarks/results/bonded_wrinkling.json: one per
    case, its 1D onset and both meshes' FE onsets."""
    cases = {}
    for r in rows:
        key = (r["ab"], r["layers"] is not None, r["mu_confinement"])
        cases.setdefault(key, {})[tuple(r["mesh"])] = r
    out = []
    for (ab, layered, mu), by_mesh in cases.items():
        r0 = next(iter(by_mesh.values()))
        tube = "one material"
        if layered:
            lay = r0["layers"]
            t = (lay["interfaces"][0] - ab) / (1.0 - ab)
            tube = f"T = {t:.2g}, M = {lay['mu_relative'][0] / lay['mu_relative'][1]:g}"
        where = "rigid wall" if mu is None else f"bonded, μ_c/μ = {mu:g}"
        flat = r0["ode_flat_minimum"]
        ode = f"{r0['g_w_ode']:.4f} ({r0['mode_ode']}; {min(flat)}–{max(flat)})"
        fe = [f"{r['g_w']:.4f} ({r['mode']}), {100 * r['relative_difference']:+.2f} %"
              for _, r in sorted(by_mesh.items())]
        out.append(f"| {ab:g} | {tube} | {where} | {ode} | {' | '.join(fe)} |")
    return out


def test_the_layers_guide_bonded_wrinkling_table_is_the_committed_results():
    """Each row of the layers guide's table of wrinkling onsets in a bonded confinement is
    benchmarks/results/bonded_wrinkling.json's (1D onset, mode and flat minimum; FE onset,
    mode and difference on both meshes)."""
    text = (DOCS / "guide" / "layers.md").read_text()
    data = json.loads((ROOT / "benchmarks" / "results" / "bonded_wrinkling.json").read_text())
    rows = _bonded_wrinkling_rows(data["rows"])
    assert len(rows) == 7
    missing = [row for row in rows if row not in text]
    assert not missing, missing


def test_the_stability_guide_first_events_are_the_committed_results():
    """The stability guide's table of first events on the mesh chosen from the modes and on
    its refinement (benchmarks/results/first_event.json): each run's mesh, its cells per
    wavelength of the flat minimum's largest mode, its first event and g, and whether the two
    levels agree; every state of every run passes the checker."""
    text = (DOCS / "guide" / "stability.md").read_text()
    runs = json.loads((ROOT / "benchmarks" / "results" / "first_event.json").read_text())["rows"]
    by_ab = {}
    for r in runs:
        assert not r["invalid_states"], (r["ab"], r["mesh"])
        assert r["level"] == 1 or r["mesh"] == [2 * v for v in by_ab[r["ab"]][1]["mesh"]]
        by_ab.setdefault(r["ab"], {})[r["level"]] = r

    def cell(r):
        event = " and ".join(r["first_event"]) if r["first_event"] else "none"
        g = "" if r["g_first_event"] is None else f" {r['g_first_event']:.2f}"
        return f"{r['mesh'][0]}×{r['mesh'][1]} ({r['cells_per_wavelength']:.1f}): {event}{g}"

    for ab, lv in by_ab.items():
        if 2 in lv:
            same = "yes" if lv[1]["first_event"] == lv[2]["first_event"] else "no"
            row = f"| {ab:g} | {cell(lv[1])} | {cell(lv[2])} | {same} |"
        else:
            row = f"| {ab:g} | {cell(lv[1])} | not run | – |"
        assert row in text, row
