"""The solves behind the paper's figures: run them, check every state, write the results JSON,
and run the longest evolution in a second process.

Drawing is not done here: each runner takes a ``draw`` callable (the functions of
:mod:`jaxgrow.figures`) and hands it finished results. ``figures_base.json`` holds the
axisymmetric runs of Figs 2, 3, 4 and 6; ``figures_evolution.json`` the self-contact runs of
Figs 7-9 (and 13), with their events, phases, geometric checks and wall times.
"""

from __future__ import annotations

import concurrent.futures
import json
import multiprocessing
import os
import sys
import time

import jax
import numpy as np

from . import theory
from .check import check_mesh_state
from .contact_tube import ContactTube
from .io import provenance, write_json, write_vtu
from .mesh import annulus_mesh
from .model import ConfinedTube

__all__ = ["EVOLUTION_RUNS", "GAP_EVOLUTION_RUN", "PARALLEL_RUN", "FIG3_AB", "fig3_g_top",
           "inner_hoop_stress", "base_results", "run_base", "pick_snapshots", "evolution_run",
           "run_evolutions", "evolution_job", "SecondProcess"]

#: the paper's three evolution figures: A/B, the g the run goes to, its figure number, δ/h
EVOLUTION_RUNS = ((0.6, 1.24, 7, 0.0), (0.75, 1.5, 9, 0.0), (0.9, 2.05, 8, 0.0))
#: Fig. 13: the evolution of A/B = 0.6 with a gap δ/h = 0.8 (contact at g₀ = 1.32)
GAP_EVOLUTION_RUN = ((0.6, 1.62, 13, 0.8),)
#: the evolution run that takes longest (A/B = 0.9, through its snap), run in a second
#: process when ``jobs`` = 2
PARALLEL_RUN = "fig8"
#: the A/B of Fig. 3's hoop-stress curves
FIG3_AB = (0.6, 0.75, 0.9)


def fig3_g_top(ab) -> float:
    """The last g of Fig. 3's run at ``ab``: 1.2 for A/B = 0.6 (the path of Figs 2 and 6),
    else 1.3 or 0.97 × the lumen-closure g if that comes first."""
    return 1.2 if ab == 0.6 else min(1.3, 0.97 * float(theory.g_close(ab)))


def inner_hoop_stress(rings, inner_radius):
    """σθθ at the inner surface, extrapolated from the three innermost ring averages.

    A quadratic in r through (r_j, σθθ_j), j = 0, 1, 2, evaluated at r = a (the FE mean inner
    radius). Returns a float (units of μ).
    """
    r, s = rings["r"][:3], rings["sigma_tt"][:3]
    return float(np.polyval(np.polyfit(r, s, 2), inner_radius))


def _path(ab, g_max, dg, n_theta, n_r, progress, label):
    tube = ConfinedTube(annulus_mesh(ab, n_theta, n_r))
    if progress:
        progress(f"[figures] {label}: A/B={ab}, g 1 → {g_max}, {tube.mesh.n_dofs} dofs")
    path = tube.grow(g_max, dg=dg)
    if path.status != "converged":
        raise RuntimeError(f"{label}: growth path failed: {path.message}")
    return tube, path


def _hoop_stress_run(tube, path, ab):
    gs, sfe = [], []
    for gk, uk, ak in zip(path.g, path.u, path.inner_radius):
        if gk <= 1.0 + 1e-9:
            continue
        rk = tube.ring_averages(uk, growth=tube.growth(gk))
        gs.append(gk)
        sfe.append(inner_hoop_stress(rk, ak))
    return {"g": gs, "sigma_tt_inner_fe": sfe,
            "sigma_tt_inner_theory": theory.sigma_tt_inner(np.asarray(gs), ab)}


def base_results(quick=False, progress=None) -> dict:
    """The axisymmetric runs of Figs 2, 3, 4 and 6 (mesh 128×16, or 96×12 with ``quick``):
    the content of ``figures_base.json``."""
    n_theta, n_r = (96, 12) if quick else (128, 16)
    data = {"mesh": {"n_theta": n_theta, "n_r": n_r, "pattern": "alternating", "grading": 1.5},
            "provenance": provenance()}
    # Figs 6 and 2: A/B = 0.6 to g = 1.2 in steps of 0.01 (g = 1.15 on the path)
    tube, path = _path(0.6, 1.2, 0.01, n_theta, n_r, progress, "Fig 2/6")
    g = np.asarray(path.g)
    err = np.abs(np.asarray(path.inner_radius) / np.asarray(path.inner_radius_theory) - 1)
    data["fig6"] = {"g": g, "inner_radius_fe": path.inner_radius,
                    "inner_radius_theory": path.inner_radius_theory, "rel_error": err}
    k = int(np.argmin(np.abs(g - 1.15)))
    rings = tube.ring_averages(path.u[k], growth=tube.growth(g[k]))
    data["fig2"] = {"g": float(g[k]), "r_fe": rings["r"], "sigma_rr_fe": rings["sigma_rr"],
                    "sigma_tt_fe": rings["sigma_tt"],
                    "sigma_rr_theory": theory.sigma_rr(rings["r"], g[k], 0.6),
                    "sigma_tt_theory": theory.sigma_tt(rings["r"], g[k], 0.6)}
    # Fig 3: σθθ(a) against g for three A/B
    data["fig3"] = {}
    for ab in FIG3_AB:
        t_ab, p_ab = ((tube, path) if ab == 0.6 else
                      _path(ab, fig3_g_top(ab), 0.02, n_theta, n_r, progress, "Fig 3"))
        data["fig3"][str(ab)] = _hoop_stress_run(t_ab, p_ab, ab)
    # Fig 4: crease onset against A/B (closed form; FE creasing is the evolution runs')
    ab = np.linspace(0.3, 0.95, 200)
    data["fig4"] = {"ab": ab, "g_crease": theory.g_crease(ab), "g_close": theory.g_close(ab)}
    return data


def run_base(out_dir, draw, quick=False, progress=None):
    """Solve :func:`base_results`, ``draw(data, out_dir)`` (returns the PNG paths) and write
    ``figures_base.json``; returns the PNG paths and the JSON's."""
    os.makedirs(out_dir, exist_ok=True)
    data = base_results(quick=quick, progress=progress)
    files = list(draw(data, out_dir))
    fj = os.path.join(out_dir, "figures_base.json")
    write_json(fj, data)
    return files + [fj]


# ---------------------------------------------------------------------- evolution (Figs 7-9)
def pick_snapshots(g, events, g_ref, n=5):
    """Indices of up to n states (sorted): the state nearest g_ref (e.g. the closed-form
    crease onset), the last state before and the first at each event, and the last state;
    filled up with evenly spaced states after g_ref."""
    g = np.asarray(g)
    last = len(g) - 1
    picks = {int(np.argmin(np.abs(g - g_ref))), last}
    for v in sorted(v for v in events.values() if v is not None):
        k = int(np.argmin(np.abs(g - v)))
        picks.update({max(k - 1, 0), k})
    picks = sorted(picks)
    if len(picks) > n:  # keep the first, the last, and the event states
        picks = picks[: n - 1] + [last]
    fill = [int(k) for k in np.linspace(picks[0], last, 2 * n) if int(k) not in picks]
    while len(picks) < n and fill:
        picks.append(fill.pop(len(fill) // 2))
        picks = sorted(set(picks))
    return picks


def _check_states(mesh, path, rc, fig_no, out_dir):
    """(g of the invalid states, a record of each) by :func:`jaxgrow.check.check_mesh_state`;
    the first three invalid states are kept as VTUs (ParaView: Warp By Vector)."""
    checks = [check_mesh_state(mesh, u, rc) for u in path.u]
    bad = [float(g) for g, c in zip(path.g, checks) if not c.valid]
    bad_why = [{"g": float(g), "message": c.message, "n_crossings": c.n_crossings,
                "crossing_pairs": c.crossing_pairs[:8], "n_inverted": c.n_inverted,
                "n_outside": c.n_outside}
               for g, c in zip(path.g, checks) if not c.valid]
    for item, k in zip(bad_why[:3], [i for i, c in enumerate(checks) if not c.valid]):
        vtu = os.path.join(out_dir, f"invalid_fig{fig_no}_g{path.g[k]:.5f}.vtu")
        write_vtu(vtu, mesh, path.u[k], {"layer": mesh.element_layer},
                  field_data={"wall_radius": rc, "g": float(path.g[k])})
        item["vtu"] = os.path.basename(vtu)
    return bad, bad_why


def _caption(spec, mesh, path, picks, events, phase, n_bad):
    ab, _, fig_no, gap = spec
    ev = ", ".join(f"{k} at g = {v:.4f}" for k, v in events.items() if v is not None) or "none"
    return (f"Fig {fig_no}: A/B = {ab}, δ/h = {gap:g}, mesh {mesh.n_theta}×{mesh.n_r}, "
            f"imperfection 0.01 h; colour: von Mises stress / μ (per panel scale). Panels at "
            f"g = " + ", ".join(f"{path.g[k]:.4f}" for k in picks)
            + f". Events: {ev}; phase {phase}; run {path.status} at g = {path.g[-1]:.4f}; "
            f"{len(path.g)} accepted states, {n_bad} invalid.")


def evolution_run(spec, n_theta, n_r, out_dir, draw, progress=None):
    """One self-contact run ``spec`` = (A/B, g_max, figure number, δ/h) on an n_theta × n_r
    mesh with a random 0.01 h imperfection (seed 0); every accepted state checked, its strip
    of states drawn by ``draw(mesh, panels, wall_radius, caption, out_png)``. Returns its
    record in ``figures_evolution.json`` and the PNG path."""
    ab, g_max, fig_no, gap = spec
    mesh = annulus_mesh(ab, n_theta, n_r).with_imperfection(0.01, seed=0)
    tube = ContactTube(mesh, gap=gap)
    if progress:
        progress(f"[figures] Fig {fig_no}: A/B={ab}, δ/h={gap}, g 1 → {g_max}, "
                 f"{mesh.n_dofs} dofs, self-contact")
    t0 = time.perf_counter()
    path = tube.grow(g_max, dg=0.01, progress=progress)
    wall_s = time.perf_counter() - t0
    events, phase = tube.events(path)
    rc = float(tube.params.wall_radius)
    bad, bad_why = _check_states(mesh, path, rc, fig_no, out_dir)
    picks = pick_snapshots(path.g, {k: events[k] for k in ("crease", "detach")},
                           float(theory.g_crease(ab, gap)))
    panels = [{"g": path.g[k], "u": path.u[k], "von_mises": tube.element_fields(
        path.u[k], growth=tube.growth(path.g[k]))["von_mises"]} for k in picks]
    caption = _caption(spec, mesh, path, picks, events, phase, len(bad))
    name = os.path.join(out_dir, f"fig{fig_no}_evolution_ab{ab:g}"
                        + (f"_gap{gap:g}" if gap else "") + ".png")
    draw(mesh, panels, rc, caption, name)
    record = {
        "ab": ab, "gap": gap, "g_contact": float(theory.g_contact(ab, gap)),
        "g_crease_theory": float(theory.g_crease(ab, gap)),
        "figure": os.path.basename(name), "g_max": g_max, "status": path.status,
        "message": path.message, "g_end": path.g[-1], "events": events, "phase": phase,
        "snapshot_g": [path.g[k] for k in picks], "accepted_states": len(path.g),
        "invalid_states_g": bad, "invalid_states": bad_why, "cutbacks": path.cutbacks,
        "wall_time_s": wall_s,
        "caption": caption,
        "path": {"g": path.g, "newton_iterations": path.newton_iterations,
                 **{k: path.extra[k] for k in (
                     "max_wall_gap", "min_groove_angle_deg", "lumen_area",
                     "active_inner_contacts", "active_outer_contacts", "hessian_negative")
                    if k in path.extra}},
    }
    return record, name


def run_evolutions(out_dir, draw, quick=False, progress=None, runs=EVOLUTION_RUNS,
                   json_name="figures_evolution.json", jobs: int = 1):
    """The paper's Figs 7–9: a self-contact run per A/B (:func:`evolution_run`; mesh 128×16,
    or 64×8 with ``quick``), each drawn by ``draw``; every accepted state is checked by
    :func:`jaxgrow.check.check_mesh_state` (no inverted triangle, no crossing boundary
    segments, no node outside the wall); the counts, the events and the run times go to
    ``json_name``. Returns the PNG paths and the JSON's.

    ``jobs`` = 2: the longest run (PARALLEL_RUN, the thin tube's snap) goes to a second,
    spawned process (:class:`SecondProcess`) while this one does the others; the runs are the
    same solves, so the results are too, and on a 2-core CPU the wall time falls from the sum
    of the runs to about the longer share. ``wall_time_s`` in the JSON is the whole call's."""
    if jobs not in (1, 2):
        raise ValueError(f"jobs must be 1 or 2; got {jobs}")
    if jobs == 2 and len(runs) > 1 and any(f"fig{r[2]}" == PARALLEL_RUN for r in runs):
        t0 = time.perf_counter()
        with SecondProcess(out_dir, draw, quick, progress is not None, runs) as second:
            if progress:
                progress(f"[figures] {PARALLEL_RUN} runs in a second process")
            files = run_evolutions(out_dir, draw, quick=quick, progress=progress,
                                   runs=second.rest, json_name=json_name)
            more, _ = second.merge(json_name, started=t0)
        return more + files

    os.makedirs(out_dir, exist_ok=True)
    t_all = time.perf_counter()
    n_theta, n_r = (64, 8) if quick else (128, 16)
    data = {"mesh": {"n_theta": n_theta, "n_r": n_r, "pattern": "alternating", "grading": 1.5},
            "imperfection": {"amplitude": 0.01, "mode": None, "seed": 0},
            "provenance": provenance(), "runs": {}}
    files = []
    for spec in runs:
        data["runs"][f"fig{spec[2]}"], name = evolution_run(spec, n_theta, n_r, out_dir, draw,
                                                            progress)
        files.append(name)
    fj = os.path.join(out_dir, json_name)
    data["jobs"] = 1
    data["wall_time_s"] = time.perf_counter() - t_all
    write_json(fj, data)
    files.append(fj)
    return files


def evolution_job(out_dir, draw, quick, runs, json_name, verbose):
    """One :func:`run_evolutions` call in a worker process (spawned: a fresh interpreter,
    so float64 is switched on here). Its progress lines go to stderr prefixed with
    "[worker]", without the per-step lines. Returns (files written, wall time in s)."""
    jax.config.update("jax_enable_x64", True)

    def say(msg):
        if verbose and not msg.startswith("g="):  # the per-step lines stay in the main process
            print(f"[worker] {msg}", file=sys.stderr, flush=True)

    t0 = time.perf_counter()
    files = run_evolutions(out_dir, draw, quick=quick, progress=say, runs=runs,
                           json_name=json_name)
    return files, time.perf_counter() - t0


class SecondProcess:
    """The PARALLEL_RUN of ``runs`` in a spawned process, started on construction; this
    process runs ``rest`` meanwhile and then calls :meth:`merge`. ``draw`` must be picklable
    (a module-level function). As a context, an exception inside it shuts the worker pool
    down before it propagates."""

    def __init__(self, out_dir, draw, quick, verbose, runs=EVOLUTION_RUNS):
        self.out_dir, self.runs = out_dir, runs
        self.part_name = f"figures_evolution_{PARALLEL_RUN}.json"
        par = tuple(r for r in runs if f"fig{r[2]}" == PARALLEL_RUN)
        self.rest = tuple(r for r in runs if f"fig{r[2]}" != PARALLEL_RUN)
        self._pool = concurrent.futures.ProcessPoolExecutor(
            max_workers=1, mp_context=multiprocessing.get_context("spawn"))
        self._future = self._pool.submit(evolution_job, out_dir, draw, quick, par,
                                         self.part_name, verbose)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:  # stop the worker pool, then let the exception through
            self._pool.shutdown(cancel_futures=True)
        return False

    def merge(self, json_name="figures_evolution.json", started=None):
        """Wait for the second process, merge its run into ``json_name`` (in the order of
        ``runs``) and return (its files, its wall time in s). ``started``: the
        ``time.perf_counter()`` at which the two-process call began; its wall time then goes
        to the JSON as ``wall_time_s``."""
        files, wall = self._future.result()
        self._pool.shutdown()
        part = os.path.join(self.out_dir, self.part_name)
        with open(os.path.join(self.out_dir, json_name)) as fh:
            merged = json.load(fh)
        with open(part) as fh:
            merged["runs"].update(json.load(fh)["runs"])
        order = [f"fig{r[2]}" for r in self.runs]
        merged["runs"] = {k: merged["runs"][k] for k in order if k in merged["runs"]}
        merged["second_process"] = PARALLEL_RUN
        merged["jobs"] = 2
        merged.pop("wall_time_s", None)  # the first process's share only
        if started is not None:
            merged["wall_time_s"] = time.perf_counter() - started
        write_json(os.path.join(self.out_dir, json_name), merged)
        os.remove(part)
        return [f for f in files if not f.endswith(".json")], wall
