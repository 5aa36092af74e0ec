"""The command line's refusals, run: every case of :data:`CASES` goes through
:func:`jaxgrow.cli.main` in this process, in a scratch folder holding the files the cases
need, with every entry point of real work (building a finite-element tube, an ODE mode
solve, a sweep, the figure and paper runs) replaced by one that raises — so a case that gets
past the checks shows up as "work started", never as a long run.

``python -m jaxgrow.cli.refusals`` prints the table of ``docs/refusals.md``: each case's class,
command line, exit code and its one line on stderr, as the code gives them. The tests run the
same cases and check the table is current, so the documentation cannot drift from the code.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import sys
import tempfile
import time

__all__ = ["CASES", "Outcome", "run_case", "run_all", "markdown_table", "WorkStarted"]

#: (class, command line) of each refusal; ``{file}`` is an existing plain file, ``{contour}`` a
#: good CSV contour (A/B 0.6), ``{...}`` the other fixtures of :func:`_fixtures`
CASES = [
    *[("output path", f"{cmd} --out {out}")
      for cmd in ("grow --ab 0.6 --g-max 1.1", "figures base", "figures evolution --quick",
                  "paper --quick", "phase --ab 0.6", "gap --gap 0,0.1",
                  "infer --observed {contour} --ab 0.6", "onset --ab 0.6 --kind crease")
      for out in ("{file}/sub", "''", "{file}", "/proc/jaxgrow-refusal")],
    ("upper bound", "grow --ab 0.6 --g-max 1.1 --n-theta 100000 --out {new}"),
    ("upper bound", "grow --ab 0.6 --g-max 1.1 --n-r 10000 --out {new}"),
    ("upper bound", "grow --ab 0.6 --g-max 1.1 --steps 1000000 --out {new}"),
    ("upper bound", "grow --ab 0.6 --g-max 1.1 --linear-solver dense --n-theta 512 --n-r 32 "
                    "--out {new}"),
    ("upper bound", "stability --ab 0.6 --n-theta 100000 --n-r 10000"),
    ("upper bound", "stability --ab 0.6 --n-max 100000"),
    ("upper bound", "infer --observed {contour} --ab 0.6 --n-theta 100000 --out {new}"),
    ("upper bound", "infer --observed {contour} --ab 0.6 --max-steps 1000000 --out {new}"),
    ("upper bound", "onset --ab 0.6 --kind crease --n-theta 100000"),
    ("upper bound", "onset --ab 0.6 --kind crease --kappa 1"),
    ("upper bound", "onset --ab 0.6 --kind crease --meshes 5"),
    ("upper bound", "phase --ab 0.5:0.9:300 --out {new}"),
    ("upper bound", "phase --ab 0.5:0.9:1000000000 --out {new}"),
    ("upper bound", "gap --gap 0:1:300 --out {new}"),
    ("upper bound", "phase --ab 0.6 --n-theta 8192 --out {new}"),
    ("upper bound", "phase --ab 0.6 --seeds 100 --out {new}"),
    ("upper bound", "phase --ab 0.6,0.9 --refine 7 --out {new}"),
    ("upper bound", "phase --ab 0.6 --amplitudes 0.01,0.5 --out {new}"),
    ("option without effect", "phase --ab 0.6 --amplitudes 0.01 --out {new}"),
    ("option without effect", "phase --ab 0.6 --amplitudes 0.01,0.02 --imperfection 0.01 "
     "--out {new}"),
    ("memory", "JAXGROW_MEMORY_LIMIT=0.5G grow --ab 0.6 --g-max 1.1 --out {new}"),
    ("memory", "JAXGROW_MEMORY_LIMIT=0.5G stability --ab 0.6"),
    ("memory", "JAXGROW_MEMORY_LIMIT=0.5G phase --ab 0.6 --out {new}"),
    ("memory", "JAXGROW_MEMORY_LIMIT=0.5G infer --observed {contour} --ab 0.6 --out {new}"),
    ("memory", "JAXGROW_MEMORY_LIMIT=0.5G onset --ab 0.6 --kind crease"),
    ("input not trusted", "infer --observed {uv_csv} --ab 0.6 --out {new}"),
    ("input not trusted", "infer --observed {failed_summary} --out {new}"),
    ("input not trusted", "infer --observed {outside_csv} --ab 0.6 --out {new}"),
    ("input not trusted", "infer --observed {nan_csv} --ab 0.6 --out {new}"),
    ("input not trusted", "infer --observed {good_summary} --ab 0.7 --out {new}"),
    ("input not trusted", "infer --observed {no_disp_vtu} --out {new}"),
    ("input not trusted", "check {no_disp_vtu} --wall-radius 1"),
    ("input not trusted", "check {quad_vtu} --wall-radius 1"),
    ("input not trusted", "check {no_wall_vtu}"),
    ("input not trusted", "phase --ab 0.6,0.6 --out {new}"),
    ("input not trusted", "gap --gap 0,0.1,0 --out {new}"),
    *[("unknown option", f"{cmd} --frobnicate") for cmd in (
        "theory --ab 0.6", "grow --ab 0.6 --g-max 1.1 --out {new}", "figures base --out {new}",
        "paper --out {new}", "check {no_wall_vtu}", "stability --ab 0.6",
        "onset --ab 0.6 --kind crease", "infer --observed {contour} --out {new}",
        "phase --ab 0.6 --out {new}", "gap --gap 0 --out {new}")],
    ("option without effect", "grow --ab 0.6 --g-max 1.1 --ds 0.01 --out {new}"),
    ("option without effect", "grow --ab 0.6 --g-max 1.1 --arclength --steps 5 --out {new}"),
    ("option without effect", "grow --ab 0.6 --g-max 1.1 --seed 3 --out {new}"),
    ("option without effect", "grow --ab 0.6 --g-max 1.1 --stability 2 --out {new}"),
    ("option without effect", "grow --ab 0.6 --g-max 1.1 --inertia --out {new}"),
    ("option without effect", "grow --ab 0.6 --g-max 1.1 --rate 0.1 --out {new}"),
    ("option without effect", "grow --ab 0.6 --g-max 1.1 --imperfection 0.01 --rate 0.1 "
                              "--arclength --out {new}"),
    ("upper bound", "grow --ab 0.6 --g-max 1.1 --imperfection 0.01 --rate 1000 --out {new}"),
    ("option without effect", "grow --ab 0.6 --g-max 1.1 --mu-confinement 1 --out {new}"),
    ("option without effect", "grow --ab 0.6 --g-max 1.1 --confinement bonded "
                              "--mu-confinement 1 --confinement-outer 4 --gap 0.1 --out {new}"),
    ("option without effect", "grow --ab 0.6 --g-max 1.1 --confinement elastic "
     "--mu-confinement 1 --confinement-outer 4 --no-self-contact --out {new}"),
    ("not available", "grow --ab 0.6 --g-max 1.1 --confinement elastic --mu-confinement 1 "
                    "--confinement-outer 4 --pattern crossed --out {new}"),
    ("upper bound", "grow --ab 0.6 --g-max 1.1 --confinement bonded --mu-confinement 0 "
                    "--confinement-outer 4 --out {new}"),
    ("upper bound", "grow --ab 0.6 --g-max 1.1 --confinement bonded --mu-confinement 1 "
                    "--confinement-outer 1 --out {new}"),
    ("option without effect", "grow --ab 0.6 --g-max 1.1 --resolve 8 --n-theta 64 --out {new}"),
    ("not available", "grow --ab 0.6 --g-max 1.1 --pattern crossed --volumetric quad "
                      "--out {new}"),
    ("upper bound", "grow --ab 0.6 --g-max 1.1 --resolve 0 --out {new}"),
    ("option without effect", "phase --ab 0.6 --batch-size 0 --out {new}"),
    ("option without effect", "phase --ab 0.6 --imperfection 0 --mode 4 --out {new}"),
    ("option without effect", "phase --ab 0.6 --verbose --quiet --out {new}"),
    ("option without effect", "phase --ab 0.7 --inner-layer 0.1,0.2 --out {new}"),
    ("option without effect", "phase --ab 0.7 --mu-confinement 1,10 --out {new}"),
    ("option without effect", "phase --ab 0.7 --inner-layer 0.1 --mu-ratio 3,30 --seeds 3 "
                              "--out {new}"),
    ("option without effect", "phase --ab 0.7 --inner-layer 0.1 --mu-ratio 3 --out {new}"),
    ("option without effect", "phase --ab 0.6 --levels 2 --out {new}"),
    ("option without effect", "phase --ab 0.7 --inner-layer 0.1 --mu-ratio 3,30 --refine 1 "
     "--out {new}"),
    ("option without effect", "phase --ab 0.7 --inner-layer 0.1,0.2 --mu-ratio 3 "
                              "--confinement elastic --mu-confinement 1,10 --out {new}"),
    ("input not trusted", "phase --ab 0.6,0.7 --inner-layer 0.1 --mu-ratio 3,30 --out {new}"),
    ("upper bound", "phase --ab 0.7 --inner-layer 0.1,1.2 --mu-ratio 3 --out {new}"),
    ("upper bound", "phase --ab 0.7 --inner-layer 0.1 --mu-ratio 0,3 --out {new}"),
    ("upper bound", "phase --ab 0.6 --confinement elastic --mu-confinement 1,10 "
                    "--confinement-outer 1 --out {new}"),
    ("not available", "phase --ab 0.6 --confinement bonded --mu-confinement 1,10 --gap 0.1 "
                      "--out {new}"),
    ("option without effect", "infer --observed {contour} --ab 0.6 --max-steps 0 --out {new}"),
    ("option without effect", "infer --observed {contour} --ab 0.6 --params layered "
                              "--out {new}"),
    ("option without effect", "infer --observed {contour} --ab 0.6 --mu-ratio 3 --out {new}"),
    ("upper bound", "infer --observed {contour} --ab 0.6 --inner-layer 1.2 --out {new}"),
    ("option without effect", "infer --observed {contour} --ab 0.6 --mode 4 --out {new}"),
    ("option without effect", "stability --ab 0.6 --ode-only --n-r 8"),
    ("option without effect", "stability --ab 0.6 --ode-only --volumetric quad"),
    ("option without effect", "stability --ab 0.6 --ode-only --confinement bonded "
                              "--mu-confinement 1 --confinement-outer 4 --gap 0.1"),
    ("option without effect", "stability --ab 0.6 --ode-only --mu-confinement 1"),
    ("option without effect", "figures base --jobs 2 --out {new}"),
    ("option without effect", "onset --ab 0.6 --kind crease --band-layers 3"),
    ("option without effect", "onset --ab 0.6 --kind crease --overwrite"),
    ("option without effect", "phase --ab 0.6 --seeds 3 --seed 2 --out {new}"),
    ("not available", "onset --ab 0.6 --kind crease --levels 1 --volumetric quad"),
    ("not available", "phase --ab 0.6 --gap 0.5 --energy --out {new}"),
    ("not available", "onset --ab 0.6 --kind crease --levels 1 --meshes 2"),
    ("option without effect", "onset --ab 0.9 --kind crease --from-ring 1.2"),
    ("upper bound", "onset --ab 0.9 --kind detach --from-ring 3"),
    ("option without effect", "onset --ab 0.9 --kind detach --ring-scale 0.5"),
    ("upper bound", "onset --ab 0.9 --kind detach --from-ring 1.2 --ring-scale 1.5"),
    ("option without effect", "onset --ab 0.75 --kind detach --lobe 0.1,1.5"),
    ("option without effect", "onset --ab 0.75 --kind detach --from-ring 1.3 --lobe 0.1,1.5 "
     "--ring-scale 0.5"),
    ("input not trusted", "onset --ab 0.75 --kind detach --from-ring 1.3 --lobe 0.1"),
    ("upper bound", "onset --ab 0.75 --kind detach --from-ring 1.3 --lobe 1.5,1.5"),
    ("option without effect", "check {no_wall_vtu} --no-wall --wall-radius 1"),
    ("earlier results", "grow --ab 0.6 --g-max 1.1 --out {grow_done}"),
    ("earlier results", "infer --observed {contour} --ab 0.6 --out {infer_done}"),
    ("earlier results", "onset --ab 0.6 --kind crease --out {onset_done}"),
    ("earlier results", "figures base --out {figures_done}"),
    ("earlier results", "paper --quick --out {paper_done}"),
    ("earlier results", "phase --ab 0.6 --imperfection 0.02 --out {sweep_done}"),
    ("earlier results", "paper --out {paper_quick_partial}"),
]


class WorkStarted(BaseException):
    """Raised by the stand-in entry points: the case got past every check. A BaseException,
    so that the command line's own failure handling (which records an Exception) lets it by."""


class Outcome(dict):
    """One case run: ``kind``, ``command``, ``code``, ``stdout``, ``stderr``, ``seconds``,
    ``written`` (paths created or changed in the scratch folder) and ``work_started``."""


def _fixtures(root: str) -> dict:
    """Create the files the cases refer to under ``root``; returns the placeholders."""
    import numpy as np

    from ..io import write_json, write_vtu
    from ..mesh import annulus_mesh

    names = {"file": "a_file", "new": "new_folder", "contour": "contour.csv", "uv_csv": "uv.csv",
             "outside_csv": "outside.csv", "nan_csv": "nan.csv",
             "failed_summary": "failed_run/summary.json", "good_summary": "a_run/summary.json",
             "no_disp_vtu": "no_displacement.vtu", "quad_vtu": "quads.vtu",
             "no_wall_vtu": "no_wall_radius.vtu", "grow_done": "grow_done",
             "infer_done": "infer_done", "onset_done": "onset_done",
             "figures_done": "figures_done", "paper_done": "paper_done",
             "sweep_done": "sweep_done", "paper_quick_partial": "paper_quick_unfinished"}
    j = lambda *p: os.path.join(root, *p)  # noqa: E731
    f = {k: j(v) for k, v in names.items()}
    with open(f["file"], "w") as fh:
        fh.write("not a folder\n")
    t = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    circle = lambda r: np.column_stack([r * np.cos(t), r * np.sin(t)])  # noqa: E731
    np.savetxt(f["contour"], circle(0.55), delimiter=",", header="x,y", comments="")
    np.savetxt(f["uv_csv"], circle(0.55), delimiter=",", header="u,v", comments="")
    np.savetxt(f["outside_csv"], circle(1.05), delimiter=",", header="x,y", comments="")
    bad = circle(0.55)
    bad[3, 0] = np.nan
    np.savetxt(f["nan_csv"], bad, delimiter=",", header="x,y", comments="")
    for name, status in (("failed_summary", "failed"), ("good_summary", "converged")):
        os.makedirs(os.path.dirname(f[name]))
        write_json(f[name], {"status": status, "message": "Newton reached max_iterations"
                             if status == "failed" else "", "parameters": {"ab": 0.6, "gap": 0.0},
                             "inner_radius": [0.6, 0.55]})
    mesh = annulus_mesh(0.6, 32, 4)
    write_vtu(f["no_wall_vtu"], mesh, np.zeros_like(mesh.nodes), {"layer": mesh.element_layer})
    _write_raw_vtu(f["no_disp_vtu"], mesh.nodes, [("triangle", mesh.triangles)])
    _write_raw_vtu(f["quad_vtu"], mesh.nodes, [("quad", np.array([[0, 1, 33, 32]]))],
                   displacement=True)
    for key, files in (("grow_done", ["summary.json"]), ("infer_done", ["estimate.json"]),
                       ("onset_done", ["onset.json"]), ("figures_done", ["figures_base.json"]),
                       ("paper_done", ["report.md", "paper.json"])):
        os.makedirs(f[key])
        for n in files:
            write_json(os.path.join(f[key], n), {"earlier": True})
    from ..sweep import SweepSettings

    os.makedirs(f["sweep_done"])
    write_json(os.path.join(f["sweep_done"], "sweep.json"), {"settings": SweepSettings().as_dict()})
    os.makedirs(os.path.join(f["paper_quick_partial"], "phase"))
    write_json(os.path.join(f["paper_quick_partial"], "phase", "sweep.json"),
               {"settings": SweepSettings(n_theta=32, n_r=4).as_dict()})
    return names


def _write_raw_vtu(path, nodes, cells, displacement=False):
    import meshio
    import numpy as np

    pts = np.column_stack([nodes, np.zeros(len(nodes))])
    meshio.write(path, meshio.Mesh(pts, cells, point_data={"displacement": np.zeros_like(pts)}
                                   if displacement else {}))


def _tree(root):
    out = {}
    for folder, _, files in os.walk(root):
        for name in files:
            p = os.path.join(folder, name)
            out[os.path.relpath(p, root)] = os.stat(p).st_mtime_ns
        out[os.path.relpath(folder, root) + os.sep] = None
    return out


@contextlib.contextmanager
def _no_work():
    """Replace the entry points of real work by ones raising :class:`WorkStarted`."""
    from .. import figures, paper, parameter_phase, sweep, wrinkling
    from ..tube import physics

    def stop(*args, **kwargs):
        raise WorkStarted

    targets = [(physics.TubePhysics, "__init__"), (wrinkling, "critical_g_mode"),
               (sweep, "run_sweep"), (parameter_phase, "run_parameter_diagram"), (figures, "base_figures"), (figures, "evolution_figures"),
               (paper, "make_paper")]
    saved = [(obj, name, getattr(obj, name)) for obj, name in targets]
    try:
        for obj, name, _ in saved:
            setattr(obj, name, stop)
        yield
    finally:
        for obj, name, old in saved:
            setattr(obj, name, old)


def run_case(kind: str, command: str, fixtures: dict, root: str) -> Outcome:
    """Run one case through :func:`jaxgrow.cli.main` (inside :func:`_no_work`), in ``root``
    (the fixtures are paths relative to it)."""
    import shlex

    from . import main

    command = command.format(**fixtures)
    words = shlex.split(command)
    env = {}
    while words and "=" in words[0] and not words[0].startswith("-"):
        key, value = words.pop(0).split("=", 1)
        env[key] = value
    before = _tree(root)
    out, err = io.StringIO(), io.StringIO()
    saved_env = {k: os.environ.get(k) for k in (*env, "JAXGROW_XLA_CACHE")}
    os.environ.update(env, JAXGROW_XLA_CACHE="off")
    started, cwd = False, os.getcwd()
    t0 = time.perf_counter()
    try:
        os.chdir(root)
        with _no_work(), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(words)
            except SystemExit as exc:  # argparse
                code = exc.code
            except WorkStarted:
                code, started = None, True
    finally:
        os.chdir(cwd)
        for k, v in saved_env.items():
            os.environ.pop(k, None) if v is None else os.environ.__setitem__(k, v)
    seconds = time.perf_counter() - t0
    after = _tree(root)
    written = sorted(p for p in after if before.get(p, "absent") != after[p])
    prefix = " ".join(f"{k}={v}" for k, v in env.items())
    return Outcome(kind=kind, command=f"{prefix} jaxgrow {' '.join(words)}".strip()
                   if env else "jaxgrow " + command, code=code, stdout=out.getvalue(),
                   stderr=err.getvalue(), seconds=seconds, written=written,
                   work_started=started)


def run_all(cases=None) -> list[Outcome]:
    """Every case of :data:`CASES` (or ``cases``), each in the same scratch folder."""
    import jax

    jax.config.update("jax_enable_x64", True)
    with tempfile.TemporaryDirectory(prefix="jaxgrow-refusals-") as root:
        fixtures = _fixtures(root)
        return [run_case(kind, cmd, fixtures, root) for kind, cmd in (cases or CASES)]


def markdown_table(outcomes) -> str:
    """The table of docs/refusals.md."""
    rows = ["| class | command | exit | message (stderr, one line) |", "|---|---|---|---|"]
    for o in outcomes:
        cmd = o["command"].replace("|", "\\|")
        line = o["stderr"].strip().replace("|", "\\|")
        rows.append(f"| {o['kind']} | `{cmd}` | {o['code']} | {line} |")
    return "\n".join(rows) + "\n"


if __name__ == "__main__":
    results = run_all()
    bad = [o for o in results if o["code"] != 2 or o["work_started"] or o["written"]]
    sys.stdout.write(markdown_table(results))
    if bad:
        print(json.dumps(bad, indent=1, default=str), file=sys.stderr)
        sys.exit(1)
