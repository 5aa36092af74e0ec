"""Phase diagrams over the material parameters at one A/B: the inner layer (thickness fraction
T, modulus ratio M = μ_inner/μ_outer) and the confinement's stiffness μ_c/μ.

Each case is a forward run with self-contact (:class:`~jaxgrow.contact_tube.ContactTube` in
the rigid wall; :class:`~jaxgrow.confinement.ElasticContactTube` or
:class:`~jaxgrow.confinement.BondedContactTube` in an elastic annulus B ≤ R ≤ D) from g = 1
in steps of ``dg``, on a mesh chosen from the modes it must carry (:func:`case_mesh`). It
records along the path:

- the **events** of :meth:`ContactTube.events` (crease: a lumen angle below 90°; detach;
  crease contact; lumen closure) and **wrinkle** (:func:`jaxgrow.folds.wrinkle_event`: the
  dominant mode of the inner radius reaches ``wrinkle_amplitude``·g·h before any crease) and
  **period doubling** (:func:`jaxgrow.folds.period_doubling`);
- the **fold shape** of every state (:class:`jaxgrow.folds.FoldShape`: dominant mode, fold
  count) and whether it passes the independent checker (:mod:`jaxgrow.check`);
- the **1D prediction** (:func:`jaxgrow.wrinkling.wrinkling_onset`, rigid wall): the onset
  g_w, its mode and the modes within 0.1 % of g_w, against which the fold count after
  wrinkling is read. In an elastic confinement the tube is less compressed at a given g than
  in the rigid wall, so the rigid wall's g_w is only a lower bound on its onset and its modes
  are not the tube's: they are recorded, not used.

The **phase** is the order of the first wrinkle, crease and detach ("wrinkle",
"wrinkle-then-crease", "crease-then-detach", …, "none"). A run stops ``past_event`` in g after
its first event (enough to count the folds) or when the lumen has closed, and at the latest
at ``g_max_fraction`` of the lumen-closure g of the base state.

A mesh with fewer than :data:`jaxgrow.resolution.MIN_CELLS_PER_WAVELENGTH` cells per
wavelength of the largest mode within 0.1 % of the 1D onset cannot carry the wrinkle: where
the run got as far as the 1D onset (its first event at or above g_w, or none), its phase is
reported as None ("unresolved"), not as the answer the mesh gives. A tube that creases or
detaches below g_w never reaches the wrinkle, and its answer stands. (In an elastic
confinement, where the 1D modes do not apply, this check is not made: read such a diagram's
fold counts with two levels.) With ``levels = 2`` every case also runs on the mesh refined by
two in both directions, and the result says whether the two levels agree on the first event.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from typing import Callable, Sequence

import numpy as np

from . import folds, resolution, theory, wrinkling
from .io import provenance, remove_unfinished_writes, write_csv, write_json
from .layers import Layers
from .model import DEFAULT_KAPPA
from .tube.params import VOLUMETRIC
from .sweep_files import load_finished, settings_conflicts

__all__ = ["ParameterCase", "ParameterSettings", "case_mesh", "run_parameter_case",
           "run_parameter_diagram", "summarize_case", "summarize_level", "table_row",
           "TABLE_COLUMNS", "phase_of_events"]

CONFINEMENT_KINDS = ("rigid", "elastic", "bonded")
#: modes whose 1D onset lies within this relative distance of the smallest one (g_n ≤ g_w(1 + ·))
FLAT_TOLERANCE = 1e-3


@dataclasses.dataclass(frozen=True)
class ParameterCase:
    """One point of a parameter diagram.

    Attributes:
        thickness: the inner layer's thickness fraction T = (C − A)/(B − A) in (0, 1), or None
            (one material).
        mu_ratio: μ_inner/μ_outer > 0 (with ``thickness``).
        mu_confinement: μ_c/μ of an elastic confinement (None: the rigid wall).
    """

    thickness: float | None = None
    mu_ratio: float | None = None
    mu_confinement: float | None = None

    @property
    def key(self) -> str:
        """File-system-safe name, e.g. ``T0.1000_M30.0000`` or ``muc1.000e+04``."""
        parts = []
        if self.thickness is not None:
            parts.append(f"T{self.thickness:.4f}_M{self.mu_ratio:.4f}")
        if self.mu_confinement is not None:
            parts.append(f"muc{self.mu_confinement:.3e}")
        return "_".join(parts) or "single"

    def layers(self, ab: float, grow: str = "both") -> Layers | None:
        if self.thickness is None:
            return None
        return Layers.inner_layer(ab, self.thickness, self.mu_ratio, grow)


@dataclasses.dataclass(frozen=True)
class ParameterSettings:
    """What every case of a parameter diagram shares.

    Attributes:
        ab: A/B; gap: δ/h (rigid or elastic confinement).
        grow: "both" or "inner" (which layers grow with g).
        confinement: "rigid", "elastic" (frictionless contact, with twice the tube's cells
            around: :func:`jaxgrow.confinement.sliding_mesh`) or "bonded"; outer: its D/B.
        n_theta, n_r: the mesh (None: :func:`jaxgrow.resolution.resolved_mesh` per case, with
            ``cells`` cells per wavelength); grading, kappa, volumetric: as ``jaxgrow grow``.
        imperfection, mode, seed: the inner surface's imperfection (relative to h).
        dg: growth step; g_max_fraction: of the base state's lumen-closure g.
        past_event: how far in g a run goes on after its first event.
        wrinkle_amplitude: the dominant-mode amplitude (relative to the grown thickness g·h)
            that marks a wrinkle.
        levels: 1, or 2 (also the mesh refined by two in both directions).
    """

    ab: float
    gap: float = 0.0
    grow: str = "both"
    confinement: str = "rigid"
    outer: float = 4.0
    n_theta: int | None = None
    n_r: int | None = None
    cells: float = resolution.DEFAULT_CELLS_PER_WAVELENGTH
    grading: float = 1.5
    kappa: float = DEFAULT_KAPPA
    volumetric: str = "element"
    imperfection: float = 0.01
    mode: int | None = None
    seed: int = 0
    dg: float = 0.005
    g_max_fraction: float = 0.98
    past_event: float = 0.05
    wrinkle_amplitude: float = folds.WRINKLE_AMPLITUDE
    levels: int = 1

    def __post_init__(self):
        theory.validate_geometry(self.ab, self.gap)
        checks = [
            (self.confinement in CONFINEMENT_KINDS, f"confinement must be one of {CONFINEMENT_KINDS}"),
            (self.outer > 1.0, "the confinement's outer radius D/B must be > 1"),
            (not (self.confinement == "bonded" and self.gap > 0), "a bonded confinement has no gap"),
            (self.levels in (1, 2), "levels must be 1 or 2"),
            (self.volumetric in VOLUMETRIC, f"volumetric must be one of {VOLUMETRIC}"),
            (0.0 < self.dg <= 0.1, "dg must lie in (0, 0.1]"),
            (self.past_event > 0, "past_event must be > 0"),
            (0.0 < self.wrinkle_amplitude < 1.0, "wrinkle_amplitude must lie in (0, 1)"),
            (0.5 < self.g_max_fraction < 1.0, "g_max_fraction must lie in (0.5, 1)"),
            ((self.n_theta is None) == (self.n_r is None), "give n_theta and n_r together"),
        ]
        for ok, msg in checks:
            if not ok:
                raise ValueError(msg)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def _confinement(settings, case):
    from .confinement import Confinement

    if settings.confinement == "rigid":
        if case.mu_confinement is not None:
            raise ValueError("mu_confinement needs an elastic or bonded confinement")
        return None
    if case.mu_confinement is None:
        raise ValueError(f"a {settings.confinement} confinement needs the case's mu_confinement")
    return Confinement(case.mu_confinement, settings.outer)


def linear_prediction(settings, layers) -> dict:
    """The rigid-wall 1D onset: g_w, its mode and the modes within FLAT_TOLERANCE of g_w
    (modes n ≤ 80, the scan widened up to resolution.MAX_MODE while they reach its end); and
    Hong's crease threshold of the base state in the rigid wall (λr/λθ = 2.4 at R = A,
    :func:`jaxgrow.theory.layered_critical_g`), the energetic threshold of a homogeneous
    surface: exact for M = 1, only a reference for a layered one or a compliant confinement."""
    hong = theory.layered_critical_g(settings.ab, layers, settings.gap)["g_crease"]
    n_max = 80
    while True:
        g_w, n_w, table = wrinkling.wrinkling_onset(settings.ab, settings.gap, n_max=n_max,
                                                    layers=layers)
        flat = [] if g_w is None else sorted(
            n for n, g in table.items() if g is not None and g <= g_w * (1 + FLAT_TOLERANCE))
        if not flat or flat[-1] < n_max or n_max >= resolution.MAX_MODE:
            return {"g_w_1d": g_w, "mode_1d": n_w, "flat_minimum": flat, "g_crease_hong": hong}
        n_max = min(2 * n_max, resolution.MAX_MODE)  # the flat minimum runs past the scan


def case_mesh(settings, case, level: int = 0) -> tuple[int, int]:
    """(n_θ, n_r) of a case at refinement ``level``: the settings' mesh, else
    :func:`jaxgrow.resolution.resolved_mesh` for the tube's 1D modes; ×2^level both ways."""
    if settings.n_theta is not None:
        n_t, n_r = settings.n_theta, settings.n_r
    else:
        choice = resolution.resolved_mesh(settings.ab, settings.gap,
                                          case.layers(settings.ab, settings.grow),
                                          cells=settings.cells, grading=settings.grading)
        n_t, n_r = choice.n_theta, choice.n_r
    return n_t * 2 ** level, n_r * 2 ** level


def _tube(settings, case, n_theta, n_r):
    from .confinement import BondedContactTube, ElasticContactTube, confined_mesh, sliding_mesh
    from .contact_tube import ContactTube
    from .mesh import annulus_mesh

    layers, conf = case.layers(settings.ab, settings.grow), _confinement(settings, case)
    kw = {"kappa": settings.kappa, "volumetric": settings.volumetric}
    mesh_kw = {"n_theta": n_theta, "n_r": n_r, "grading": settings.grading, "layers": layers}
    imperfect = (lambda m: m.with_imperfection(settings.imperfection, mode=settings.mode,
                                               seed=settings.seed)
                 if settings.imperfection > 0 else m)
    if conf is None:
        mesh = annulus_mesh(settings.ab, n_theta, n_r, grading=settings.grading,
                            interfaces=() if layers is None else layers.radii)
        return ContactTube(imperfect(mesh), gap=settings.gap, layers=layers, **kw), None
    if settings.confinement == "elastic":
        mesh = sliding_mesh(settings.ab, conf, gap=settings.gap, **mesh_kw)
        return ElasticContactTube(imperfect(mesh), conf, layers, **kw), conf
    return BondedContactTube(imperfect(confined_mesh(settings.ab, conf, **mesh_kw)), conf,
                             layers, **kw), conf


def _g_max(settings, case, layers, conf) -> float:
    """g_max_fraction of the base state's lumen-closure g (capped at 4 where it stays open)."""
    if conf is None:
        close = theory.layered_critical_g(settings.ab, layers, settings.gap)["g_close"]
    else:
        close = theory.compliant_g_close(settings.ab, layers, settings.gap, conf.mu,
                                         conf.outer, 4.0) or 4.0
    return 1.0 + settings.g_max_fraction * (close - 1.0)


def phase_of_events(events: dict) -> str:
    """The order of the first wrinkle, crease and detach: their names joined by "-then-"
    (ties in that order), or "none"."""
    seen = sorted((g, i, name) for i, name in enumerate(("wrinkle", "crease", "detach"))
                  if (g := events.get(name)) is not None)
    return "-then-".join(name for _, _, name in seen) or "none"


def _checker(mesh, conf, settings):
    """The independent check of one state (every boundary of the mesh, the wall where rigid)."""
    from .check import boundary_edges_from_triangles, check_state

    edges = boundary_edges_from_triangles(np.asarray(mesh.triangles))
    rc = float(theory.confinement_radius(settings.ab, settings.gap)) if conf is None else None
    return lambda u: check_state(mesh.nodes, np.asarray(u), mesh.triangles, edges, rc).valid


def _run_level(settings, case, n_theta, n_r, progress):
    tube, conf = _tube(settings, case, n_theta, n_r)
    mesh, layers = tube.mesh, case.layers(settings.ab, settings.grow)
    shape = lambda u: folds.fold_shape(mesh.nodes, mesh.inner_nodes, u, settings.ab)  # noqa: E731
    shapes = []  # the fold shape of each accepted state, as the path grows

    def stop(path):
        shapes.extend(shape(u) for u in path.u[len(shapes):])
        events, _ = tube.events(path)
        events["wrinkle"], _ = folds.wrinkle_event(path.g, shapes, events["crease"],
                                                   settings.wrinkle_amplitude)
        first = min((g for k, g in events.items() if k in ("wrinkle", "crease", "detach")
                     and g is not None), default=None)
        if events["lumen_closed"] is not None:
            return "the lumen has closed"
        if first is not None and path.g[-1] >= first + settings.past_event - 1e-12:
            return f"{settings.past_event:g} in g past the first event"
        return None

    t0 = time.perf_counter()
    g_max = _g_max(settings, case, layers, conf)
    path = tube.grow(g_max, dg=settings.dg, progress=progress, stop=stop)
    path_events, _ = tube.events(path)
    valid = _checker(mesh, conf, settings)
    contacts = path.extra.get("active_inner_contacts", [0] * len(path.g))
    states = [{"g": float(g), **shape(u).describe(), "valid": bool(valid(u)),
               "newton_iterations": int(it), "self_contacts_inner": int(c)}
              for g, u, it, c in zip(path.g, path.u, path.newton_iterations, contacts)]
    return {"n_theta": n_theta, "n_r": n_r, "g_max": g_max, "status": str(path.status),
            "message": path.message, "g_last": float(path.g[-1]), "path_events": path_events,
            "all_valid": all(s["valid"] for s in states), "states": states,
            "wall_time_s": time.perf_counter() - t0}


#: what a level's run stores; the rest of a level's record is derived from these
RUN_KEYS = ("n_theta", "n_r", "g_max", "status", "message", "g_last", "path_events",
            "all_valid", "states", "wall_time_s")
SHAPE_KEYS = ("mode", "amplitude", "depth", "folds", "deep_folds")


def _developed_wrinkle(states, ev):
    """The state of the grown wrinkle: the last before the next event after the wrinkle (a
    crease or detachment changes the surface's shape), else the run's last; None where the tube
    did not wrinkle."""
    if ev["wrinkle"] is None:
        return None
    later = [g for k in ("crease", "detach") if (g := ev[k]) is not None and g > ev["wrinkle"]]
    return [st for st in states if not later or st["g"] < min(later)][-1]


def summarize_level(run: dict, settings: ParameterSettings) -> dict:
    """A level's run (:data:`RUN_KEYS`) with its events (the path's, ``wrinkle`` and
    ``period_doubling``), phase, the folds and dominant mode of the grown wrinkle
    (:func:`_developed_wrinkle`), at the wrinkle event and at the end of the run, and the inner
    surface's self-contacts at the end."""
    run = {k: run[k] for k in RUN_KEYS}
    g = [st["g"] for st in run["states"]]
    shapes = [folds.FoldShape(**{k: st[k] for k in SHAPE_KEYS}) for st in run["states"]]
    events = dict(run["path_events"])
    events["wrinkle"], k_w = folds.wrinkle_event(g, shapes, events["crease"],
                                                 settings.wrinkle_amplitude)
    events["period_doubling"] = None if k_w is None else folds.period_doubling(g, shapes, k_w)
    grown = _developed_wrinkle(run["states"], events)
    return {**run, "events": events, "phase": phase_of_events(events),
            "folds": None if grown is None else grown["folds"],
            "fold_mode": None if grown is None else grown["mode"],
            "folds_at_wrinkle": None if k_w is None else shapes[k_w].folds,
            "mode_at_wrinkle": None if k_w is None else shapes[k_w].mode,
            "folds_final": shapes[-1].folds, "mode_final": shapes[-1].mode,
            "self_contact_at_end": run["states"][-1]["self_contacts_inner"]}


def summarize_case(settings: ParameterSettings, case: ParameterCase, linear: dict,
                   runs: Sequence[dict]) -> dict:
    """The answer of a case from its levels' runs (:func:`summarize_level`) and the 1D
    prediction ``linear``: the finest level's ``phase`` (None where that mesh cannot carry the
    1D modes, with ``unresolved_reason``), ``events`` and fold counts; ``folds`` (at the end of
    the run, where the wrinkle has grown) and whether they lie in the 1D flat minimum;
    ``converged`` (two levels: whether they give the same first event; one: None)."""
    runs = [summarize_level(r, settings) for r in runs]
    top = runs[-1]
    n_need = max(linear["flat_minimum"], default=None)
    cpw = None if n_need is None else top["n_theta"] / n_need
    first_g = min((g for k, g in top["events"].items() if k in ("wrinkle", "crease", "detach")
                   and g is not None), default=None)
    reached = linear["g_w_1d"] is not None and (first_g is None or first_g >= linear["g_w_1d"])
    if settings.confinement != "rigid":  # the rigid wall's modes are not this tube's
        reached = False
    unresolved = None
    if reached and cpw < resolution.MIN_CELLS_PER_WAVELENGTH:
        unresolved = (f"{top['n_theta']} cells around give {cpw:.1f} per wavelength of the 1D "
                      f"mode {n_need}; a mesh needs ≥ {resolution.MIN_CELLS_PER_WAVELENGTH} "
                      "to carry it")
    firsts = [r["phase"].split("-then-")[0] for r in runs]
    seen = sorted(g for k, g in top["events"].items() if k in ("wrinkle", "crease", "detach")
                  and g is not None)
    margin = None if len(seen) < 2 else seen[1] - seen[0]
    flat, n_folds = linear["flat_minimum"], top["folds"]
    return {"key": case.key, "case": dataclasses.asdict(case), "settings": settings.as_dict(),
            "linear": linear, "cells_per_wavelength": cpw, "unresolved_reason": unresolved,
            "phase": None if unresolved else top["phase"], "events": top["events"],
            "folds": n_folds, "fold_mode": top["fold_mode"],
            "folds_at_wrinkle": top["folds_at_wrinkle"],
            "folds_final": top["folds_final"],
            "folds_in_flat_minimum": None if n_folds is None or not flat
            else bool(min(flat) <= n_folds <= max(flat)),
            "first_margin": margin, "order_within_step": margin is not None
            and margin <= settings.dg * (1 + 1e-9),
            "converged": None if len(runs) < 2 else len(set(firsts)) == 1,
            "all_valid": all(r["all_valid"] for r in runs),
            "status": "incomplete" if any(r["status"] == "failed" for r in runs) else "complete",
            "levels": runs}


def run_parameter_case(settings: ParameterSettings, case: ParameterCase,
                       progress: Callable[[str], None] | None = None) -> dict:
    """Run one case on each level (the module doc) and :func:`summarize_case` it: a
    JSON-ready dict with the case, settings, 1D prediction, each level's run and the answer."""
    layers = case.layers(settings.ab, settings.grow)
    _confinement(settings, case)  # checks the case against the settings
    linear = linear_prediction(settings, layers)
    runs = [_run_level(settings, case, *case_mesh(settings, case, k), progress)
            for k in range(settings.levels)]
    return summarize_case(settings, case, linear, runs)


#: columns of ``results.csv``
TABLE_COLUMNS = ("key", "thickness", "mu_ratio", "mu_confinement", "n_theta", "n_r", "phase",
                 "mesh_phase", "order_within_step", "converged", "g_wrinkle", "g_crease",
                 "g_detach", "g_period_doubling", "g_crease_contact", "g_lumen_closed", "g_w_1d",
                 "mode_1d", "flat_minimum", "g_crease_hong", "folds", "fold_mode",
                 "folds_in_flat_minimum", "folds_at_wrinkle", "folds_final", "g_end",
                 "all_valid", "unresolved_reason")


def table_row(r: dict) -> dict:
    """The :data:`TABLE_COLUMNS` row of a case's answer (:func:`summarize_case`)."""
    ev, top, lin = r["events"], r["levels"][-1], r["linear"]
    flat = lin["flat_minimum"]
    return {"key": r["key"], **r["case"], "n_theta": top["n_theta"], "n_r": top["n_r"],
            "phase": r["phase"], "mesh_phase": top["phase"],
            "order_within_step": r["order_within_step"], "converged": r["converged"],
            "g_wrinkle": ev["wrinkle"], "g_crease": ev["crease"], "g_detach": ev["detach"],
            "g_period_doubling": ev["period_doubling"], "g_crease_contact": ev["crease_contact"],
            "g_lumen_closed": ev["lumen_closed"], "g_w_1d": lin["g_w_1d"],
            "mode_1d": lin["mode_1d"], "g_crease_hong": lin["g_crease_hong"],
            "flat_minimum": None if not flat else str(flat[0]) if len(flat) == 1
            else f"{min(flat)}-{max(flat)}", "folds": r["folds"], "g_end": top["g_last"],
            "fold_mode": r["fold_mode"], "folds_in_flat_minimum": r["folds_in_flat_minimum"],
            "folds_at_wrinkle": r["folds_at_wrinkle"], "folds_final": r["folds_final"],
            "all_valid": r["all_valid"], "unresolved_reason": r["unresolved_reason"]}


def run_parameter_diagram(settings: ParameterSettings, cases: Sequence[ParameterCase], out_dir,
                          progress: Callable[[str], None] | None = None,
                          case_progress: Callable[[str], None] | None = None,
                          argv=None) -> list[dict]:
    """Run every case, resumably (a finished ``cases/<key>.json`` with the same settings is
    kept), writing ``results.json``/``results.csv`` after each case and ``phase.png`` at the
    end. ``out_dir`` holding a diagram with other settings is a ValueError."""
    cases = list(dict.fromkeys(cases))
    if not cases:
        raise ValueError("no cases to run")
    conflicts = settings_conflicts(out_dir, settings)
    if conflicts:
        raise ValueError(f"out_dir {os.fspath(out_dir)!r} holds a diagram with other settings "
                         f"({'; '.join(conflicts)}): use another folder, or remove that one")
    os.makedirs(os.path.join(out_dir, "cases"), exist_ok=True)
    remove_unfinished_writes(os.path.join(out_dir, "cases"))  # a killed run's leftovers
    t0, rows = time.perf_counter(), []
    for i, case in enumerate(cases):
        path = os.path.join(out_dir, "cases", case.key + ".json")
        r = load_finished(path, settings)
        if r is not None:  # the answer is derived afresh from the stored runs
            fresh = summarize_case(settings, case, r["linear"], r["levels"])
            if json.dumps(fresh, sort_keys=True, default=str) != \
                    json.dumps(r, sort_keys=True, default=str):
                write_json(path, fresh)
            r = fresh
        else:
            if progress:
                n_t, n_r = case_mesh(settings, case, settings.levels - 1)
                progress(f"[{i + 1}/{len(cases)}] {case.key}: running (finest mesh "
                         f"{n_t}×{n_r})")
            r = run_parameter_case(settings, case, case_progress)
            write_json(path, r)
        rows.append(r)
        _write_tables(out_dir, settings, rows, argv, time.perf_counter() - t0)
        if progress:
            ev = r["events"]
            progress(f"[{i + 1}/{len(cases)}] {case.key}: {r['phase'] or 'unresolved'} "
                     f"(wrinkle {ev['wrinkle']}, crease {ev['crease']}, detach {ev['detach']}; "
                     f"folds {r['folds']}; 1D g_w "
                     f"{r['linear']['g_w_1d']}, mode {r['linear']['mode_1d']})")
    from .parameter_phase_plot import diagram_figure

    diagram_figure(settings, [table_row(r) for r in rows], os.path.join(out_dir, "phase.png"))
    return rows


def _write_tables(out_dir, settings, rows, argv, wall_time):
    table = [table_row(r) for r in rows]
    write_json(os.path.join(out_dir, "results.json"),
               {"provenance": provenance(argv), "settings": settings.as_dict(),
                "columns": list(TABLE_COLUMNS), "cases": table, "wall_time_s": wall_time,
                "definitions": DEFINITIONS})
    write_csv(os.path.join(out_dir, "results.csv"), TABLE_COLUMNS, table)


#: what the results' columns mean (written into results.json)
DEFINITIONS = {
    "phase": "order of the first wrinkle, crease and detach ('-then-'); None where the mesh "
             "cannot carry the 1D modes (unresolved_reason)",
    "g_wrinkle": "first g where the inner radius's dominant mode n ≥ 2 has amplitude ≥ "
                 "wrinkle_amplitude·g·h, before any crease",
    "g_crease": "first g with a lumen angle below 90°",
    "g_detach": "first g with an outer node farther than 0.01 g₀h from the wall or confinement",
    "g_period_doubling": "first g after the wrinkle where the folds at least half as deep as "
                         "the deepest number ≤ 0.6 × the folds at the wrinkle",
    "folds": "where the tube wrinkled: the ridges into the lumen (runs below "
             "r̄ − ¼(r̄ − r_min) of the low-passed inner radius) at the last state before the "
             "next event (crease, detach), else at the run's end (past_event beyond its first "
             "event)",
    "fold_mode": "the dominant mode n ≥ 2 of the inner radius at that state (equal to the "
                 "folds for a regular wrinkle; they differ where the wrinkle is still small or "
                 "localizing into a crease)",
    "flat_minimum": "the 1D modes whose onset g lies within 0.1 % of the smallest",
    "folds_at_wrinkle": "the ridges at the wrinkle event itself (amplitude still small)",
    "folds_final": "the ridges at the run's last state, whatever came first",
    "g_end": "g of the run's last state (the finest level's)",
    "g_w_1d": "rigid-wall 1D wrinkling onset (jaxgrow.wrinkling), its mode mode_1d",
    "mesh_phase": "the phase the finest mesh gives, resolved or not",
    "order_within_step": "the first two events lie within one growth step dg of each other: "
                         "their order is not resolved by the steps",
    "g_crease_hong": "Hong's crease threshold of the base state in the rigid wall (λr/λθ = "
                     "2.4 at R = A): exact for one material there, only a reference for a "
                     "layered surface or a compliant confinement",
    "converged": "levels = 2: the mesh and its refinement by two give the same first event",
}
