"""Growth path by load stepping in uniform isotropic g: tangent predictor, Newton corrector,
cut-back on failure.

The driver sees the tube through its public methods (``initial_displacement``, ``growth``,
``observables``, ``mesh``, ``clip_step``) and the load step through a strategy
(:mod:`jaxgrow.drivers.strategy`); the per-path :class:`~jaxgrow.drivers.strategy.StepMemory`
is a local value.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Callable

import jax.numpy as jnp
import numpy as np

from .. import theory
from ..solvers.newton import NewtonStatus, status_message
from .path import GrowthPath, PathStatus, SolveFailed
from .predictor import predict
from .strategy import StepMemory

__all__ = ["GrowOptions", "grow", "record_state", "predict_step"]


@dataclasses.dataclass(frozen=True)
class GrowOptions:
    """Attributes:
        growth_factor: after an accepted step the increment grows by this factor (up to dg);
        cut_factor: after a failed step it is multiplied by this."""

    growth_factor: float = 2.0
    cut_factor: float = 0.5


def record_state(tube, steps, memory, path: GrowthPath, g, y, params, extra, progress,
                 keep_states, *, iterations, residual, backtracks=0, projected=0, suffix=""):
    """Append the accepted state y at growth g (observables, closed form, the strategy's
    records) to ``path``; prints one progress line. Returns the updated memory.

    Where the tube's linear solver reveals the inertia, the number of negative eigenvalues of
    the exact Hessian at y goes to ``extra["hessian_negative"]`` (one factorization, no
    eigen-solve; −1 where that factorization failed), and a change from the previous state is
    listed in ``path.inertia_changes`` (g and arc length, where known, on both sides, and the counts): an equilibrium with a
    negative eigenvalue is unstable, and a change between two states brackets a fold or a
    bifurcation (``kind`` "count change"; an arc-length run refines it to "fold" where dg/ds
    changed sign over the same step, else "bifurcation")."""
    y_dev = y
    y = np.asarray(y)
    obs = tube.observables(y, params, tube.growth(g))
    path.g.append(float(g))
    if keep_states or not path.u:
        path.u.append(y.reshape(-1, 2))
    else:
        path.u[-1] = y.reshape(-1, 2)
    for k, v in obs.items():
        getattr(path, k).append(v)
    ab, rc = tube.mesh.ab, float(params.wall_radius)
    gap_now = (rc - 1.0) / (1.0 - ab)
    layers = getattr(tube, "layers", None)
    closed_form = getattr(tube, "inner_radius_closed_form", None)
    if closed_form is not None:  # a model with its own closed form (a compliant confinement)
        a_theory = closed_form(g)
    else:
        a_theory = (theory.inner_radius(g, ab, gap_now) if layers is None
                    else theory.layered_state(g, ab, layers, gap_now).a)
    path.inner_radius_theory.append(float(a_theory))
    path.newton_iterations.append(int(iterations))
    path.residual.append(float(residual))
    path.backtracks.append(int(backtracks))
    path.projected.append(int(projected))
    records, memory = steps.record(memory, y, params, g, extra)
    for k, v in records.items():
        path.extra.setdefault(k, []).append(v)
    if tube.solver.provides_inertia:
        try:
            n_neg = tube.hessian_inertia(y_dev, g, params,
                                         steps.inertia_args(y_dev, params, extra))
        except RuntimeError:  # a failed factorization: the count is unknown (−1)
            n_neg = -1
        counts = path.extra.setdefault("hessian_negative", [])
        counts.append(n_neg)
        if len(counts) > 1 and counts[-2] != n_neg and min(counts[-2:]) >= 0:
            _inertia_change(path, counts)
        suffix = (f"  unstable ({n_neg} negative)" if n_neg > 0 else "") + suffix
    if progress is not None:
        progress(
            f"g={g:.5f}  newton={int(iterations):2d}  residual={float(residual):.1e}"
            f"  a/B={obs['inner_radius']:.6f} (closed form {path.inner_radius_theory[-1]:.6f})"
            + suffix + steps.progress_suffix(path)
        )
    return memory


def _inertia_change(path: GrowthPath, counts) -> None:
    """Record the change of the negative count between the last two accepted states."""
    rec = {"g_before": path.g[-2], "g_after": path.g[-1], "negative_before": int(counts[-2]),
           "negative_after": int(counts[-1]), "kind": "count change"}
    s = path.extra.get("arclength")
    tg = path.extra.get("tangent_g")
    if s is not None and len(s) >= 1:  # arc-length runs append these after the record
        rec["arclength_before"] = float(s[-1])
    if tg is not None and len(tg) >= 1:
        rec["tangent_g_before"] = float(tg[-1])
    path.inertia_changes.append(rec)


def predict_step(tube, steps, y_cur, g, g_try, params, extra, y_prev=None, g_prev=None):
    """The predictor at g_try from the accepted state y_cur at g (eager), with the strategy's
    tangent and step bound (:func:`jaxgrow.drivers.predictor.predict`)."""
    has_prev = y_prev is not None
    return predict(
        y_cur, jnp.asarray(steps.tangent(y_cur, params, g, extra)), g, g_try,
        y_cur if y_prev is None else y_prev, g - 1.0 if g_prev is None else g_prev, has_prev,
        clip=lambda y, dy: tube.clip_step(y, dy, params),
        max_step=lambda y, dy: steps.predictor_max_step(y, dy, params))


def start_displacement(tube, params, y_start):
    """The first solve's start, (2N,) float64: the tube's stress-free state when ``y_start``
    is None, else ``y_start`` given as (2N,) or as a path's (N, 2) nodal displacements."""
    if y_start is None:
        return tube.initial_displacement(params)
    y = np.asarray(y_start, dtype=np.float64)
    n = tube.mesh.n_dofs
    if y.shape not in ((n,), (n // 2, 2)):
        raise ValueError(f"y_start must have shape ({n},) or ({n // 2}, 2) (this tube's "
                         f"{n // 2} nodes); got {y.shape}")
    if not np.all(np.isfinite(y)):
        raise ValueError("y_start has non-finite entries")
    return jnp.asarray(y.ravel())


def grow(tube, steps, g_max: float, dg: float = 0.01, g_start: float = 1.0, params=None,
         min_dg: float = 1e-5, progress: Callable[[str], None] | None = None,
         throw: bool = False, keep_states: bool = True, g_stops=(), y_start=None,
         stop: Callable[[GrowthPath], str | None] | None = None,
         options: GrowOptions = GrowOptions()) -> GrowthPath:
    """Increase uniform isotropic g from g_start to g_max in steps dg (cut back on failure).

    Each step starts from the tangent predictor y + Δg·dy/dg (the strategy's ``tangent``),
    pulled back inside the feasible set if needed, and is solved by Newton; where the
    tangent is not finite (singular Hessian) the secant of the last two states is used. A
    failed step is retried with half the increment (``cutbacks`` counts these); once the
    increment would fall below ``min_dg`` the path stops with ``status`` "failed" and a
    message (``throw``: raise :class:`SolveFailed`, with the path so far, instead). The increment
    grows back (×2, up to dg) after each success.

    ``progress`` receives one line per accepted step (the CLI passes a stderr printer).
    ``g_stops``: growth ratios the path must land on exactly (e.g. snapshots).
    ``y_start``: the first Newton solve (at g_start) starts from this state, (2N,) or a
    path's (N, 2) ``u``, instead of the stress-free one (e.g. a state computed elsewhere
    at g_start).
    ``stop(path)``: called after each accepted step; a returned string ends the path
    with ``status`` "stopped" and that string as the message.
    """
    params = tube.params if params is None else params
    if not (math.isfinite(g_max) and g_max > g_start):
        raise ValueError(f"g_max must be finite and > g_start={g_start}; got {g_max}")
    if not (math.isfinite(dg) and dg > 0):
        raise ValueError(f"dg must be finite and > 0; got {dg}")
    t0 = time.perf_counter()
    path = GrowthPath()
    memory = StepMemory()

    def record(g, state, extra, memory):
        return record_state(tube, steps, memory, path, g, state.y, params, extra, progress,
                            keep_states, iterations=int(state.iteration),
                            residual=float(state.residual), backtracks=int(state.n_backtracks),
                            projected=int(state.n_projected))

    def fail(msg):
        path.end(PathStatus.FAILED, msg, time.perf_counter() - t0)
        if throw:
            raise SolveFailed(msg, path)
        return path

    y0 = start_displacement(tube, params, y_start)
    state, extra, memory = steps.solve(memory, y0, params, g_start)
    if int(state.status) != NewtonStatus.CONVERGED:
        return fail(f"initial solve at g={g_start}: {status_message(state.status)}")
    memory = record(g_start, state, extra, memory)
    g, step = g_start, dg
    y_prev, g_prev = None, None
    y_cur = state.y
    while g < g_max - 1e-12:
        stops = [s for s in g_stops if g + 1e-12 < s < g_max]
        g_try = min([g + step, g_max, *stops])
        y_pred = predict_step(tube, steps, y_cur, g, g_try, params, extra, y_prev, g_prev)
        state, extra_new, memory = steps.solve(memory, y_pred, params, g_try)
        if int(state.status) == NewtonStatus.CONVERGED:
            extra = extra_new
            y_prev, g_prev, y_cur, g = y_cur, g, state.y, g_try
            memory = record(g, state, extra_new, memory)
            step = min(dg, options.growth_factor * step)
            reason = None if stop is None else stop(path)
            if reason:
                return path.end(PathStatus.STOPPED, str(reason), time.perf_counter() - t0)
            continue
        path.cutbacks += 1
        step *= options.cut_factor
        if step < min_dg:
            return fail(f"step to g={g_try:.6f} failed and the increment fell below "
                        f"min_dg={min_dg}: {status_message(state.status)}")
    return path.end(PathStatus.CONVERGED, "reached g_max", time.perf_counter() - t0)
