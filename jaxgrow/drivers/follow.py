"""Pseudo-arc-length continuation of a growth path in (u, g), with folds located by bisection
and, optionally, bifurcations found from changes of the Hessian's negative eigenvalue count.

The algorithm and metric are :mod:`jaxgrow.solvers.continuation`'s; this driver starts the
path (from a Newton equilibrium, a saved point, or a branch switch), records each accepted
point like :func:`~jaxgrow.drivers.grow.grow` does, and runs the stability bookkeeping. It
sees the tube through its public methods and the load step through a strategy.
"""

from __future__ import annotations

import math
import time

import jax
import jax.numpy as jnp
import numpy as np

from ..solvers.continuation import ContinuationOptions, continue_path, initial_point, switch_branch
from ..solvers.continuation import step as continuation_step
from ..solvers.newton import NewtonStatus, status_message
from .grow import record_state, start_displacement
from .path import GrowthPath, PathStatus, SolveFailed, StartRecord
from .strategy import StepMemory

__all__ = ["follow", "bisect_bifurcation"]

#: a change in the count of negatives whose bisected |λ| exceeds this times the largest of the
#: k computed is a negative eigenvalue leaving (or entering) that set, not a crossing
CROSSING_RTOL = 1e-3


def _start(tube, steps, problem, step_fn, params, opts, g_start, y_start, direction, branch,
           start):
    """(start point, first record, args, g_b or None), or a failure message as a str."""
    if start is not None:
        start = jax.tree_util.tree_map(lambda a: jnp.asarray(a, jnp.float64), start)
        args = steps.continuation_args(start.y, params)
        return start, StartRecord(iteration=0, residual=float("nan")), args, None
    if branch is None:
        y0 = start_displacement(tube, params, y_start)
        state, _, _ = steps.solve(StepMemory(), y0, params, g_start)
        if int(state.status) != NewtonStatus.CONVERGED:
            return f"initial solve at g={g_start}: {status_message(state.status)}"
        args = steps.continuation_args(state.y, params)
        return initial_point(problem, state.y, g_start, args, direction, opts), state, args, None
    y_b, g_b, mode, eps = branch
    y_b = jnp.asarray(np.asarray(y_b).ravel(), jnp.float64)
    args = steps.continuation_args(y_b, params)
    start, state = switch_branch(problem, y_b, g_b, jnp.asarray(np.asarray(mode).ravel()),
                                 float(eps), args, opts, step_fn=step_fn)
    if int(state.status) != NewtonStatus.CONVERGED:
        return "branch switch: the corrector did not converge"
    return start, state, args, float(g_b)


class _Stability:
    """Per-point eigenvalues along an arc-length path, and the folds' and bifurcations'
    critical modes."""

    def __init__(self, tube, step_fn, params, k):
        self.tube, self.step_fn, self.params, self.k = tube, step_fn, params, k
        self.fold_modes, self.bifurcations, self.prev = [], [], {}

    def at_point(self, path, pt, a, cp, g, tg):
        r = self.tube.lowest_modes(pt.y, g, self.params, self.k, args=a)
        lam = np.asarray(r.values)
        path.extra.setdefault("lowest_eigenvalues", []).append(lam.tolist())
        path.extra.setdefault("n_negative", []).append(int(np.sum(lam < 0)))
        # the count that triggers a bisection: the factorization's inertia where the solver
        # reveals it (exact, however many negatives), else the negatives among the k computed
        counts = path.extra.get("hessian_negative")
        n_neg = counts[-1] if counts and counts[-1] >= 0 else int(np.sum(lam < 0))
        # a fold found in this step is listed before its first point past it (this one): its
        # critical mode is this point's eigenvector of smallest |λ|
        for _ in cp.folds[len(self.fold_modes):]:
            vec = np.asarray(r.vectors)[:, int(np.argmin(np.abs(lam)))]
            self.fold_modes.append((self.tube.mode_number(vec, self.params), vec.reshape(-1, 2)))
        prev = self.prev
        last = prev.get("pt")
        if (last is not None and n_neg != prev["n_neg"]
                and np.sign(float(last.tlam)) == np.sign(tg)):
            found = bisect_bifurcation(self.tube, self.step_fn, last, cp.ds[-1], a, prev["n_neg"],
                                       n_neg, cp.s[-1] - cp.ds[-1], self.params, self.k)
            if abs(found[0]["eigenvalue"]) <= CROSSING_RTOL * prev["scale"]:
                self.bifurcations.append(found)
            else:
                path.extra["ignored_count_changes"] = path.extra.get("ignored_count_changes", 0) + 1
        prev.update(pt=pt, n_neg=n_neg, scale=float(np.max(np.abs(lam))))

    def finish(self, path):
        for f, (mode, vec) in zip(path.folds, self.fold_modes):
            f["mode"] = mode
            path.critical_modes.append(vec)
        for rec, y_b, vec in self.bifurcations:
            path.folds.append(rec)
            path.fold_states.append(y_b)
            path.critical_modes.append(vec)
        order = np.argsort([f["arclength"] for f in path.folds], kind="stable")
        path.folds = [path.folds[i] for i in order]
        path.fold_states = [path.fold_states[i] for i in order]
        path.critical_modes = [path.critical_modes[i] for i in order]


def follow(tube, steps, g_max: float, ds: float = 0.01, ds_min: float = 1e-6,
           ds_max: float = 0.05, g_start: float = 1.0, y_start=None, params=None,
           direction: float = 1.0, g_min: float | None = None, max_steps: int = 5000,
           y_weight: float | None = None, options: ContinuationOptions | None = None,
           stop=None, progress=None, keep_states: bool = True, locate_folds: bool = True,
           stability: int = 0, branch: tuple | None = None, start=None,
           throw: bool = False) -> GrowthPath:
    """Pseudo-arc-length continuation of the equilibrium path in (u, g) (uniform g).

    Unlike :func:`~jaxgrow.drivers.grow.grow`, g may decrease along the path: a snap-through or snap-back is
    followed along its unstable part instead of jumped over, and each fold of g (a limit
    point, t_g = 0) is located by bisection and listed in ``path.folds``. The start is the
    Newton equilibrium at g_start (from ``y_start`` or the stress-free state). The run
    stops when g ≥ g_max, g ≤ g_min (default: below g_start − 0.5), ``stop(point)``
    returns a reason, or after max_steps. Per point ``path.extra`` holds ``arclength``,
    ``tangent_g`` (dg/ds) and ``step_jump`` (metric distance from the previous point; a
    step is rejected when it exceeds 3 ds, see
    :func:`jaxgrow.solvers.continuation.continue_path`).

    ``stability`` = k > 0: at every accepted point the k eigenvalues of smallest |λ|
    (the tube's ``lowest_modes``) go to ``extra["lowest_eigenvalues"]`` and the number of
    negative ones to ``extra["n_negative"]``. Where the negative count changes over a step
    with no fold (the factorization's inertia, ``extra["hessian_negative"]``, where the linear
    solver reveals it; else ``n_negative``), a bifurcation is listed in ``path.folds`` (kind "bifurcation", g located by
    bisection, ``mode``: the crossing eigenvector's wavenumber); a change whose bisected
    eigenvalue is not ≈ 0 (|λ| > 10⁻³ × the largest of the k) is only counted in
    ``extra["ignored_count_changes"]``. ``n_negative`` is the inertia only while it is
    small; ``hessian_negative`` always is. The eigenvector of every fold and bifurcation is in ``path.critical_modes``.

    ``branch = (y_b, g_b, mode, eps)`` starts instead on the branch bifurcating from y_b
    at g_b along ``mode``, at metric distance eps (the sign picks the half of a
    pitchfork); see :func:`jaxgrow.solvers.continuation.switch_branch`. ``start``: resume
    from a :class:`~jaxgrow.solvers.continuation.PathPoint` (e.g. ``path.last_point``);
    the arc length restarts at 0. ``throw``: raise :class:`SolveFailed` (with the path so far)
    when the path fails, instead of returning it with status FAILED.
    """
    params = tube.params if params is None else params
    if not (math.isfinite(g_max) and g_max > 0):
        raise ValueError(f"g_max must be finite and > 0; got {g_max}")
    g_min = g_start - 0.5 if g_min is None else g_min
    w = tube.default_y_weight() if y_weight is None else float(y_weight)
    opts = (ContinuationOptions(rtol=tube.options.rtol, y_weight=w) if options is None
            else options._replace(y_weight=w))
    t0 = time.perf_counter()
    path = GrowthPath()
    problem = tube.continuation_problem(on_branch=branch is not None)
    step_fn = jax.jit(lambda pt, h, a, st: continuation_step(problem, pt, h, a, opts, st))
    began = _start(tube, steps, problem, step_fn, params, opts, g_start, y_start, direction,
                   branch, start)
    if isinstance(began, str):
        return _failed(path.end(PathStatus.FAILED, began, time.perf_counter() - t0), throw)
    start, state, args, g_b = began
    if g_b is not None:
        g_min = min(g_min, g_b - 0.5)
    stab = _Stability(tube, step_fn, params, stability) if stability > 0 else None
    memory = [StepMemory()]

    def on_accept(pt, a, cp):
        first = len(cp.lam) == 1
        g, tg = float(pt.lam), float(pt.tlam)
        memory[0] = record_state(
            tube, steps, memory[0], path, g, pt.y, params, steps.continuation_extra(a), progress,
            keep_states, iterations=int(state.iteration) if first else cp.iterations[-1],
            residual=float(state.residual) if first else cp.residual[-1],
            suffix=f"  s={cp.s[-1]:.4f}  dg/ds={tg:+.3f}")
        path.extra.setdefault("arclength", []).append(cp.s[-1])
        path.extra.setdefault("tangent_g", []).append(tg)
        path.extra.setdefault("step_jump", []).append(cp.jump[-1])
        change = path.inertia_changes[-1] if path.inertia_changes else None
        if change is not None and "arclength_after" not in change and not first:
            change["arclength_after"], change["tangent_g_after"] = cp.s[-1], tg
            flipped = np.sign(change.get("tangent_g_before", tg)) != np.sign(tg)
            change["kind"] = "fold" if flipped else "bifurcation"
        if stab is not None:
            stab.at_point(path, pt, a, cp, g, tg)

    def stop_rule(pt):
        g = float(pt.lam)
        if g >= g_max - 1e-12:
            return f"reached g_max={g_max}"
        if g <= g_min:
            return f"g fell below g_min={g_min}"
        return stop(pt) if stop is not None else None

    def fold_progress(line):
        if progress is not None and not line.startswith("s="):
            progress(line)

    cpath = continue_path(problem, start, args, ds=ds, ds_min=ds_min, ds_max=ds_max,
                          max_steps=max_steps, stop=stop_rule, options=opts, step_fn=step_fn,
                          refresh_args=steps.refresh_args, on_accept=on_accept,
                          locate_folds=locate_folds, keep_states=False, progress=fold_progress)
    path.folds = [{"g": f.lam, "arclength": f.s, "kind": f.kind} for f in cpath.folds]
    path.fold_states = [np.asarray(f.y).reshape(-1, 2) for f in cpath.folds]
    if stab is not None:
        stab.finish(path)
    path.cutbacks = cpath.rejected
    path.last_point = cpath.last
    status = (PathStatus.FAILED if cpath.status == "failed" else PathStatus.STOPPED
              if cpath.message.startswith("max_steps") else PathStatus.CONVERGED)
    return _failed(path.end(status, cpath.message, time.perf_counter() - t0), throw)


def _failed(path: GrowthPath, throw: bool) -> GrowthPath:
    """The path, or (``throw`` and a failed path) :class:`SolveFailed` carrying it."""
    if throw and path.status == PathStatus.FAILED:
        raise SolveFailed(path.message, path)
    return path


def bisect_bifurcation(tube, step_fn, pt, h, args, n0, n1, s0, params, k, halvings=14):
    """Bisect the step (pt, length h) for the first change of the number of negative
    eigenvalues from n0 (counted by the factorization where the linear solver reveals the
    inertia, so each bisection point costs one factorization; else by the k eigenvalues).
    Returns (record, state (N, 2), eigenvector (N, 2)) at the first point
    found past the change (within h·2⁻ʰᵃˡᵛⁱⁿᵍˢ of it in arc length)."""
    lo, hi = 0.0, h
    best = None

    def modes_at(new):
        r = tube.lowest_modes(new.y, float(new.lam), params, k, args=args)
        lam = np.asarray(r.values)
        j = int(np.argmin(np.abs(lam)))
        return lam, np.asarray(r.vectors)[:, j], float(lam[j])

    def count_at(new):
        """(negative count, modes or None): from the factorization where the solver reveals
        the inertia (no eigen-solve), else from the k eigenvalues."""
        if tube.solver.provides_inertia:
            return tube.hessian_inertia(new.y, float(new.lam), params, args), None
        m = modes_at(new)
        return int(np.sum(m[0] < 0)), m

    for _ in range(halvings):
        mid = 0.5 * (lo + hi)
        new, st = step_fn(pt, mid, args, None)
        if int(st.status) != NewtonStatus.CONVERGED:
            break
        n_mid, modes = count_at(new)
        if n_mid == n0:
            lo = mid
        else:
            hi = mid
            best = (new, modes)
    if best is None:  # nothing converged past the change: the step's end point
        new, _ = step_fn(pt, h, args, None)
        best = (new, None)
    new, modes = best
    _, vec, lam_b = modes_at(new) if modes is None else modes
    rec = {"g": float(new.lam), "arclength": float(s0 + hi), "kind": "bifurcation",
           "mode": tube.mode_number(vec, params), "negative_before": int(n0),
           "negative_after": int(n1), "eigenvalue": lam_b, "arclength_bracket": float(hi - lo)}
    return rec, np.asarray(new.y).reshape(-1, 2), vec.reshape(-1, 2)
