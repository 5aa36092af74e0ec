"""Sweeps over tube geometries (A/B, δ/h): batched runs, events and the phase of each case.

Every case of a sweep shares one :class:`SweepSettings` (mesh resolution, material,
imperfection, growth steps); a case is its geometry :class:`Case` (A/B, δ/h). Cases share one
mesh topology, so the smooth part of their paths runs as one batch. A case runs in two stages:

1. **Smooth stage (batched).** The wall-only tube (:class:`~jaxgrow.model.ConfinedTube`)
   grows on the grid g = g₀·s, s = 1, 1 + Δs, 1 + 2Δs, … (g₀ = 1 + δ/B is the growth
   ratio of first contact), from the stress-free state at g₀ shrunk to d̂/2 inside the wall
   (for δ = 0 exactly how :meth:`ConfinedTube.grow` starts). Each step uses the
   predictor of :func:`jaxgrow.drivers.predictor.predict` (clipped at the wall) and a Newton solve. The whole batch advances together through one jit-compiled
   ``jax.vmap``-ed step (``method="vmap"``), or case by case through the same step without
   vmap (``method="sequential"``). A case leaves this stage at its first Newton failure, or
   once its inner surface starts to fold (smallest lumen angle below ``smooth_angle_deg``)
   or its outer surface starts to lift (wall gap above a tenth of the detachment
   threshold). Up to there no self-contact is possible, so each state is also an
   equilibrium of the self-contact model.
2. **Contact stage (per case).** :class:`~jaxgrow.contact_tube.ContactTube` (IPC
   self-contact; cut-backs, PSD fallback, relaxation through snaps) continues from the last
   smooth state on the same grid to g_max = ``g_max_fraction``·g_close. It stops early
   once the tube has detached (the phase is then known) or the lumen has closed.

Events and the phase come from :func:`jaxgrow.tube.events.path_events` on the two stages
together. Steps, the smallest step and the snap threshold are all scaled by g₀ and the
imperfection is relative to h, so a case with a gap is the zero-gap case magnified by g₀
up to the wall barrier's d̂ (fixed in reference units): in this quasi-static model every
critical g should be g₀ times its zero-gap value (see :func:`scaled_events`).

:func:`run_sweep` writes one JSON file per case (atomically, so a killed sweep resumes by
skipping finished cases), a results table (``results.json``, ``results.csv``) that depends
only on the cases and settings, and ``sweep.json`` with the provenance and timings. Batches
can be farmed out to a ``dask.distributed`` cluster (``client=``).
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from typing import Callable, Iterable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from . import theory
from .drivers.strategy import StepMemory
from .io import provenance, remove_unfinished_writes, write_json
from .mesh import annulus_mesh
from .model import DEFAULT_KAPPA
from .tube.events import DETACH_THRESHOLD
from .tube.params import VOLUMETRIC
from .smooth_stage import smooth_stage
from .sweep_files import (RESULT_COLUMNS, load_finished, phase_boundaries, result_row,
                          settings_conflicts, write_tables)
from .solvers.newton import NewtonStatus

__all__ = ["Case", "SweepSettings", "smooth_stage", "run_case", "run_batch", "run_sweep",
           "scaled_events", "parse_range", "phase_boundaries", "settings_conflicts",
           "RESULT_COLUMNS", "MAX_RANGE_COUNT"]

EVENT_NAMES = ("crease", "crease_contact", "detach", "lumen_closed")

@dataclasses.dataclass(frozen=True)
class Case:
    """One geometry: A/B in (0, 1) and gap δ/h ≥ 0."""

    ab: float
    gap: float = 0.0

    def __post_init__(self):
        theory.validate_geometry(self.ab, self.gap)

    @property
    def key(self) -> str:
        """File-system-safe, unique name, e.g. ``ab0.6000_gap0.0000``."""
        return f"ab{self.ab:.4f}_gap{self.gap:.4f}"

    @property
    def g_contact(self) -> float:
        """g₀ = 1 + δ/B: the growth ratio at which the stress-free tube reaches the wall."""
        return float(theory.g_contact(self.ab, self.gap))


@dataclasses.dataclass(frozen=True)
class SweepSettings:
    """What every case of a sweep shares (see the module docstring for the protocol).

    Attributes:
        n_theta, n_r, grading, pattern: the mesh (:func:`jaxgrow.annulus_mesh`).
        kappa: κ/μ.
        volumetric: the volumetric term per triangle ("element") or on each quad's mean J
            ("quad"; :class:`jaxgrow.model.ConfinedTube`).
        imperfection, mode, seed: inner-surface imperfection (relative to h; a single mode
            or random per node), as ``jaxgrow grow``.
        dg: step in g/g₀ (so the step in g is dg·g₀).
        g_max_fraction: each case runs to this fraction of its lumen-closure ratio g_close.
        smooth_angle_deg: the smooth stage ends once a lumen angle falls below this.
        detach_threshold, crease_angle_deg, closure_fraction: event definitions
            (:func:`jaxgrow.contact_tube.path_events`).
        max_contact_steps: cap on accepted contact-stage steps (0: none).
        refine_bisections: the crease and detach events are located between the grid
            points by this many bisections of the step in which they occur (each a solve
            from the last state before the event), so their resolution is dg·g₀/2^k.
    """

    n_theta: int = 64
    n_r: int = 8
    grading: float = 1.5
    pattern: str = "alternating"
    kappa: float = DEFAULT_KAPPA
    volumetric: str = "element"
    imperfection: float = 0.01
    mode: int | None = None
    seed: int = 0
    dg: float = 0.01
    g_max_fraction: float = 0.98
    smooth_angle_deg: float = 120.0
    detach_threshold: float = DETACH_THRESHOLD
    crease_angle_deg: float = 90.0
    closure_fraction: float = 0.01
    max_contact_steps: int = 0
    refine_bisections: int = 5

    def __post_init__(self):
        checks = [
            (self.n_theta >= 16, "n_theta must be ≥ 16"),
            (self.n_r >= 2, "n_r must be ≥ 2"),
            (0.0 <= self.imperfection < 0.2, "imperfection must lie in [0, 0.2)"),
            (0.0 < self.dg <= 0.1, "dg must lie in (0, 0.1]"),
            (0.5 < self.g_max_fraction < 1.0, "g_max_fraction must lie in (0.5, 1)"),
            (90.0 <= self.smooth_angle_deg < 180.0, "smooth_angle_deg must lie in [90, 180)"),
            (self.detach_threshold > 0, "detach_threshold must be > 0"),
            (self.kappa > 0, "kappa must be > 0"),
            (self.volumetric in VOLUMETRIC, f"volumetric must be one of {VOLUMETRIC}"),
            (not (self.volumetric == "quad" and self.pattern == "crossed"),
             "volumetric 'quad' needs the 'alternating' or 'one-way' pattern"),
        ]
        for ok, msg in checks:
            if not ok:
                raise ValueError(msg)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)

    def mesh(self, case: Case):
        m = annulus_mesh(case.ab, n_theta=self.n_theta, n_r=self.n_r, pattern=self.pattern,
                         grading=self.grading)
        if self.imperfection > 0:
            m = m.with_imperfection(self.imperfection, mode=self.mode, seed=self.seed)
        return m

    def g_max(self, case: Case) -> float:
        return self.g_max_fraction * float(theory.g_close(case.ab, case.gap))


#: the most values a ``start:stop:count`` range may have
MAX_RANGE_COUNT = 10000


def parse_range(text: str, name: str = "range") -> list[float]:
    """``"a:b:n"`` → n values from a to b inclusive (n ≤ :data:`MAX_RANGE_COUNT`); ``"x"`` or
    ``"x,y,z"`` → those values."""
    text = text.strip()
    try:
        if ":" in text:
            a, b, n = text.split(":")
            a, b, n = float(a), float(b), int(n)
            if n < 1 or (n == 1 and a != b) or n > MAX_RANGE_COUNT:
                raise ValueError
            return [a] if n == 1 else [float(v) for v in np.linspace(a, b, n)]
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"{name}: expected 'start:stop:count' (count in [1, {MAX_RANGE_COUNT}])"
                         f" or comma-separated numbers; got {text!r}") from None


# ---------------------------------------------------------------------- stage 2 and one case
def _record_keys():
    return ("min_groove_angle_deg", "active_inner_contacts", "active_outer_contacts",
            "max_wall_gap", "lumen_area")


def _contact_stage(case: Case, settings: SweepSettings, smooth: dict,
                   progress: Callable[[str], None] | None = None):
    from .contact_tube import ContactTube

    g0 = case.g_contact
    mesh = settings.mesh(case)
    ct = ContactTube(mesh, gap=case.gap, kappa=settings.kappa, snap_dg=1e-3 * g0,
                     volumetric=settings.volumetric)
    h = (1.0 - case.ab) * g0  # thickness and lumen as the tube reaches the wall
    lumen_min = settings.closure_fraction * math.pi * (g0 * case.ab)**2

    def stop(path):
        e = path.extra
        if e["max_wall_gap"][-1] > settings.detach_threshold * h:
            return "detached"
        if e["lumen_area"][-1] < lumen_min:
            return "lumen closed"
        if settings.max_contact_steps and len(path.g) > settings.max_contact_steps:
            return f"max_contact_steps={settings.max_contact_steps}"
        return None

    g_start = smooth["g"][-1]
    g_max = settings.g_max(case)
    if g_start >= g_max - 1e-12:
        path = None
        # the smooth stage reached g_max: record its last state once with the contact model
        records = ct.contact_record(smooth["y"], ct.build_contact(smooth["y"]))
        return ct, path, {k: [records[k]] for k in _record_keys()}
    path = ct.grow(g_max, dg=smooth["dg"], g_start=g_start, y_start=smooth["y"],
                   min_dg=1e-5 * g0, keep_states=True, stop=stop, progress=progress)
    return ct, path, None


def run_case(case: Case, settings: SweepSettings, smooth: dict | None = None,
             progress: Callable[[str], None] | None = None) -> dict:
    """Both stages for one case (``smooth``: its stage-1 result, computed if None).

    Returns a JSON-ready dict: the case, ``events`` (g of first occurrence or None),
    ``events_scaled`` (divided by g₀), ``phase``, ``complete`` (False when the contact stage
    failed before g_max, detachment or lumen closure: the phase is then what was seen up to
    ``g_end``), the closed-form crease ratio, the path's key records, and timings."""
    from .tube.events import path_events, phase_of

    t0 = time.perf_counter()
    if smooth is None:
        smooth = smooth_stage([case], settings)[0]
    ct, path, last = _contact_stage(case, settings, smooth, progress)
    n1 = len(smooth["g"])
    g_list = list(smooth["g"])
    rec = {"max_wall_gap": list(smooth["max_wall_gap"]),
           "min_groove_angle_deg": list(smooth["min_groove_angle_deg"]),
           "active_inner_contacts": [0] * n1, "active_outer_contacts": [0] * n1,
           "lumen_area": list(smooth["lumen_area"])}
    if path is not None:
        # the contact stage's first state re-solves the last smooth state: replace it
        for key in rec:
            rec[key][-1:] = list(path.extra[key])
        g_list[-1:] = list(path.g)
        status, message = path.status, path.message
        complete = path.status == "converged" or path.message in ("detached", "lumen closed")
        stage2 = {"steps": len(path.g) - 1, "cutbacks": path.cutbacks, "status": path.status,
                  "message": path.message,
                  "relaxation_steps": int(np.sum(path.extra.get("relaxation_steps", [0])))}
    else:
        for key in rec:
            rec[key][-1:] = last[key]
        status, message, complete = "converged", "reached g_max in the smooth stage", True
        stage2 = {"steps": 0, "cutbacks": 0, "status": "skipped", "message": message,
                  "relaxation_steps": 0}
    events, phase = path_events(g_list, rec, case.ab, settings.detach_threshold,
                                settings.closure_fraction, settings.crease_angle_deg,
                                g_contact=case.g_contact)
    events_grid = dict(events)
    resolution = {}
    if path is not None and settings.refine_bisections > 0:
        h = (1.0 - case.ab) * case.g_contact
        tests = {"crease": lambda r: r["min_groove_angle_deg"] < settings.crease_angle_deg,
                 "detach": lambda r: r["max_wall_gap"] > settings.detach_threshold * h}
        for name, hit in tests.items():
            if events[name] is None:
                continue
            j = int(np.argmin(np.abs(np.asarray(path.g) - events[name])))
            if j == 0:  # already at the contact stage's first state: nothing to bisect
                continue
            events[name], resolution[name] = _refine_event(
                ct, path.g[j - 1], path.u[j - 1].ravel(), path.g[j], hit,
                settings.refine_bisections)
        phase = phase_of(events["crease"], events["detach"])
    g0 = case.g_contact
    return {
        "case": dataclasses.asdict(case), "key": case.key, "settings": settings.as_dict(),
        "status": status, "message": message, "complete": bool(complete), "phase": phase,
        "events": events, "events_scaled": scaled_events(events, g0), "g_contact": g0,
        "events_grid": events_grid, "event_resolution": resolution,
        "g_crease_theory": float(theory.g_crease(case.ab, case.gap)),
        "g_close": float(theory.g_close(case.ab, case.gap)), "g_max": settings.g_max(case),
        "g_end": float(g_list[-1]),
        "smooth_stage": {"steps": n1 - 1, "g_end": smooth["g"][-1], "reason": smooth["reason"],
                         "newton_iterations": smooth["newton_iterations"]},
        "contact_stage": stage2,
        "path": {"g": g_list, **{k: rec[k] for k in ("max_wall_gap", "min_groove_angle_deg",
                                                     "active_inner_contacts", "lumen_area")}},
        "timing": {"contact_stage_s": time.perf_counter() - t0},
    }


def _refine_event(ct, g_lo, y_lo, g_hi, hit, bisections):
    """Bisect [g_lo, g_hi] (no event at g_lo, the event at g_hi) by solves from the last
    state without the event. Returns (g_hi, bracket width); stops early if a solve fails."""
    steps = ct.steps()
    for _ in range(bisections):
        g_mid = 0.5 * (g_lo + g_hi)
        # the snap relaxation applies to steps from the last state without the event
        state, extra, _ = steps.solve(StepMemory(g_accepted=g_lo), jnp.asarray(y_lo), ct.params,
                                      g_mid)
        if int(state.status) != NewtonStatus.CONVERGED:
            break
        if hit(ct.contact_record(state.y, extra["contact"])):
            g_hi = g_mid
        else:
            g_lo, y_lo = g_mid, np.asarray(state.y)
    return float(g_hi), float(g_hi - g_lo)


def scaled_events(events: dict, g_contact: float) -> dict:
    """Each event's g divided by g₀ = 1 + δ/B (None stays None)."""
    return {k: (None if v is None else v / g_contact) for k, v in events.items()}


def run_batch(cases: Sequence[Case], settings: SweepSettings, method: str = "vmap",
              progress: Callable[[str], None] | None = None) -> list[dict]:
    """Both stages for a batch of cases (one topology): the smooth stage batched by
    ``method``, then each case's contact stage. Enables float64 (an entry point for dask
    workers). Each result carries ``timing.smooth_stage_s`` (the batch's, shared)."""
    jax.config.update("jax_enable_x64", True)
    t0 = time.perf_counter()
    smooth = smooth_stage(cases, settings, method)
    t_smooth = time.perf_counter() - t0
    out = []
    for c, s in zip(cases, smooth):
        try:
            r = run_case(c, settings, s, progress)
        except Exception as exc:  # a failed case is recorded, never stops the sweep
            r = _failed_case(c, settings, f"{type(exc).__name__}: {exc}")
        r["timing"]["smooth_stage_s"] = t_smooth
        r["timing"]["smooth_method"] = method
        r["timing"]["batch_size"] = len(cases)
        out.append(r)
    return out


def _failed_case(case, settings, reason):
    return {"case": dataclasses.asdict(case), "key": case.key, "settings": settings.as_dict(),
            "status": "failed", "message": reason, "complete": False, "phase": "undetermined",
            "events": {k: None for k in EVENT_NAMES},
            "events_scaled": {k: None for k in EVENT_NAMES}, "g_contact": case.g_contact,
            "g_crease_theory": float(theory.g_crease(case.ab, case.gap)),
            "g_close": float(theory.g_close(case.ab, case.gap)), "g_max": settings.g_max(case),
            "g_end": None, "timing": {}}


# ---------------------------------------------------------------------- the sweep driver
def run_sweep(cases: Iterable[Case], settings: SweepSettings, out_dir, method: str = "auto",
              batch_size: int = 0, client=None, progress: Callable[[str], None] | None = None,
              case_progress: Callable[[str], None] | None = None, argv=None) -> list[dict]:
    """Run every case, resumably, writing under ``out_dir``:

    - ``cases/<key>.json``: the full result of each case (:func:`run_case`), written
      atomically when the case finishes; an existing file with the same settings means the
      case is done and it is skipped (so rerunning a killed sweep finishes it);
    - ``results.json`` / ``results.csv``: one row per finished case (:data:`RESULT_COLUMNS`),
      rewritten after each batch; they depend only on the cases and settings, so a resumed
      sweep ends with the same files as an uninterrupted one;
    - ``sweep.json``: provenance, the method and why, timings.

    ``method``: "vmap", "sequential" or "auto" (= sequential on this CPU, where vmap measured
    3× slower: see ``benchmarks/sweep.py``; the reason is recorded in ``sweep.json``). The
    vmapped step gives bitwise the same states for a case whatever its batch; "sequential"
    compiles another program, whose states differ at round-off (~1e-11), which a snap can
    amplify into another bisection outcome.
    ``batch_size``: cases per batch (0: all remaining cases in one batch, or one per worker
    with ``client``). ``client``: a ``dask.distributed.Client``; each batch is one task.
    ``progress`` gets one line per finished case; ``case_progress`` the contact stage's
    per-step lines. Returns the results of all cases (finished earlier or now). A case that
    failed (an exception) is run again; ``out_dir`` holding a sweep with other settings is a
    ValueError naming the fields that differ (:func:`settings_conflicts`)."""
    cases = list(dict.fromkeys(cases))  # unique, order kept
    if not cases:
        raise ValueError("no cases to run")
    conflicts = settings_conflicts(out_dir, settings)
    if conflicts:
        raise ValueError(f"out_dir {os.fspath(out_dir)!r} holds a sweep with other settings "
                         f"({'; '.join(conflicts)}): use another folder, or remove that one")
    if method not in ("auto", "vmap", "sequential"):
        raise ValueError(f"method must be 'auto', 'vmap' or 'sequential'; got {method!r}")
    os.makedirs(os.path.join(out_dir, "cases"), exist_ok=True)
    remove_unfinished_writes(os.path.join(out_dir, "cases"))  # a killed run's leftovers
    t0 = time.perf_counter()
    done, todo = {}, []
    for c in cases:
        r = load_finished(os.path.join(out_dir, "cases", c.key + ".json"), settings)
        (done.__setitem__(c.key, r) if r is not None else todo.append(c))
    skipped = len(done)
    if batch_size <= 0:
        n_workers = len(client.scheduler_info()["workers"]) if client is not None else 1
        batch_size = max(1, math.ceil(len(todo) / max(n_workers, 1)))
    batches = [todo[i:i + batch_size] for i in range(0, len(todo), batch_size)]
    if method == "auto":
        used, why = "sequential", (
            "auto: sequential. Measured (benchmarks/results/sweep.json, 8 cases on 64x8, 2-core "
            "CPU): the vmapped smooth stage took 3.0x as long as the sequential one, because a "
            "vmapped batch advances in lock-step (every step runs as many Newton iterations as "
            "its slowest member, and the batch as many steps as its longest path) and the sparse "
            "solve runs on the CPU either way")
    else:
        used, why = method, "requested"
    n_total, n_done = len(cases), len(done)

    def finish(results):
        nonlocal n_done
        for r in results:
            write_json(os.path.join(out_dir, "cases", r["key"] + ".json"), r)
            done[r["key"]] = r
            n_done += 1
            if progress is not None:
                ev = r["events"]
                progress(f"[{n_done}/{n_total}] {r['key']}: {r['phase']}"
                         f"{'' if r['complete'] else ' (incomplete)'}  crease={_fmt(ev['crease'])}"
                         f"  detach={_fmt(ev['detach'])}  end g={_fmt(r['g_end'])}"
                         f"  {r['status']}: {r['message']}")
        write_tables(out_dir, settings, [result_row(r) for r in done.values()])

    if progress is not None and skipped:
        progress(f"{skipped} of {n_total} cases already finished in {out_dir}; skipping them")
    if client is None:
        for b in batches:
            finish(run_batch(b, settings, used, case_progress))
    else:
        from dask.distributed import as_completed

        futures = [client.submit(run_batch, b, settings, used, pure=False) for b in batches]
        for fut in as_completed(futures):
            finish(fut.result())
    if not batches:
        write_tables(out_dir, settings, [result_row(r) for r in done.values()])
    meta = {"provenance": provenance(argv), "settings": settings.as_dict(),
            "cases": [dataclasses.asdict(c) for c in cases], "method": used, "why": why,
            "batches": [[c.key for c in b] for b in batches], "skipped": skipped,
            "dask": None if client is None else {"workers": len(client.scheduler_info()["workers"])},
            # a vmapped batch is sharded over this many local devices (of this process)
            "vmap_devices": jax.local_device_count(backend="cpu") if used == "vmap" else None,
            "wall_time_s": time.perf_counter() - t0}
    write_json(os.path.join(out_dir, "sweep.json"), meta)
    return [done[c.key] for c in cases]


def _fmt(v):
    return "-" if v is None else f"{v:.5f}"
