"""Pseudo-arc-length continuation of R(y, λ) = 0 (Keller), with bordered linear solves.

Generic: the solver sees a residual, its Jacobian, ∂R/∂λ and a linear solve, never meshes.
A path point is (y, λ) with its unit tangent t = (t_y, t_λ) in the metric

    ‖(Δy, Δλ)‖² = w²·|Δy|² + Δλ²          (w = ``ContinuationOptions.y_weight``).

One continuation step of length ds from (y₀, λ₀, t):

1. **Predictor** (y, λ) = (y₀, λ₀) + ds·t, shortened if needed so that the trial state stays
   feasible (``max_step``, e.g. no inverted element, no node at the wall).
2. **Corrector**: Newton on the augmented system

       R(y, λ) = 0,     N(y, λ) = w²·t_y·(y − y₀) + t_λ·(λ − λ₀) − ds = 0.

   Each iteration factorises J = ∂R/∂y once and solves it for two right-hand sides
   (block elimination of the bordered matrix [[J, R_λ], [w²t_yᵀ, t_λ]]):

       J a = −R,  J b = −R_λ,   δλ = −(N + w²·t_y·a)/(t_λ + w²·t_y·b),   δy = a + δλ·b.

   The step is capped by ``max_step`` and backtracked (halving) on the merit
   ‖R‖²/scale² + N²/ds² (Armijo, slope −2·merit). Converged when ‖R‖ ≤ rtol·scale and
   |N| ≤ rtol·ds. The bordered matrix stays regular at a fold of λ, where J is singular;
   the elimination then divides by a small number, which the merit check guards.
3. **New tangent** at the converged point from the same bordering: J b = −R_λ,
   t_λ = 1/(w²·t_y,old·b + t_λ,old), t_y = t_λ·b, normalised. This orients t along the old
   tangent, so the path goes on through a fold (t_λ changes sign) instead of turning back.

``step`` is pure (jit/vmap); :func:`continue_path` is the Python driver: adaptive ds, stop
rules, rejection of jumps, fold location by bisection, a refresh hook for auxiliary data
(e.g. contact candidate lists) and resumption from a saved :class:`PathPoint`.
"""

from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .newton import NewtonStatus

__all__ = ["ContinuationProblem", "ContinuationOptions", "PathPoint", "CorrectorState",
           "CorrectorStatus", "initial_point", "tangent_at", "corrector_init",
           "corrector_step", "corrector_solve", "step", "continue_path", "ContinuationPath",
           "Fold", "switch_branch", "save_point", "load_point"]


#: the corrector's result codes: those of Newton (same values) but DIVERGED
CorrectorStatus = enum.IntEnum("CorrectorStatus", {m.name: m.value for m in NewtonStatus
                                                   if m.name != "DIVERGED"})


_MESSAGES = {
    CorrectorStatus.RUNNING: "still running",
    CorrectorStatus.CONVERGED: "converged",
    CorrectorStatus.MAX_ITERATIONS: "the corrector reached max_iterations",
    CorrectorStatus.LINE_SEARCH_FAILED: "the corrector's line search found no acceptable step",
    CorrectorStatus.NONFINITE: "a non-finite residual or direction appeared in the corrector",
    CorrectorStatus.NEEDS_REFRESH: "auxiliary data must be rebuilt around the current state",
}


def corrector_message(status) -> str:
    return _MESSAGES[CorrectorStatus(int(status))]


class ContinuationProblem(NamedTuple):
    """R(y, λ) = 0 as callables of (y, lam, args); y is 1-D, lam a scalar.

    Attributes:
        residual: R(y, lam, args) -> (n,).
        jacobian: ∂R/∂y (y, lam, args) -> any pytree understood by ``linear_solve``.
        residual_lam: ∂R/∂λ (y, lam, args) -> (n,).
        linear_solve: (J, rhs) -> J⁻¹ rhs for rhs of shape (n,) and (n, k).
        residual_scale: args -> scalar; convergence is ‖R‖₂ ≤ rtol·scale.
        max_step: (y, p, args) -> largest feasible step along p (None: +inf).
        project: (y, p, args) -> p with exact symmetry directions removed (None: identity).
        refresh: (y, args) -> bool, true when ``args`` must be rebuilt around y (None: never).
    """

    residual: Callable
    jacobian: Callable
    residual_lam: Callable
    linear_solve: Callable
    residual_scale: Callable
    max_step: Callable | None = None
    project: Callable | None = None
    refresh: Callable | None = None


class ContinuationOptions(NamedTuple):
    rtol: float = 1e-9
    max_iterations: int = 25
    max_backtracks: int = 30
    armijo: float = 1e-4
    safety: float = 0.9
    y_weight: float = 1.0


class PathPoint(NamedTuple):
    """A converged point (y, λ) with its unit tangent (t_y, t_λ) (a pytree of arrays)."""

    y: jax.Array
    lam: jax.Array
    ty: jax.Array
    tlam: jax.Array


class CorrectorState(NamedTuple):
    y: jax.Array
    lam: jax.Array
    residual: jax.Array  # ‖R‖ / scale
    constraint: jax.Array  # |N| / ds
    iteration: jax.Array
    status: jax.Array
    n_backtracks: jax.Array


def _proj(problem, y, p, args):
    return p if problem.project is None else problem.project(y, p, args)


def _normalise(ty, tlam, w):
    n = jnp.sqrt(w**2 * jnp.vdot(ty, ty) + tlam**2)
    return ty / n, tlam / n


def tangent_at(problem: ContinuationProblem, y, lam, args, ty_old, tlam_old,
               options: ContinuationOptions = ContinuationOptions()):
    """Unit tangent at a solution (y, λ), oriented so that its bordered product with the old
    tangent (t_y,old, t_λ,old) is positive (see module doc, item 3). Returns (t_y, t_λ)."""
    w = options.y_weight
    J = problem.jacobian(y, lam, args)
    b = _proj(problem, y, problem.linear_solve(J, -problem.residual_lam(y, lam, args)), args)
    tlam = 1.0 / (w**2 * jnp.vdot(ty_old, b) + tlam_old)
    return _normalise(tlam * b, tlam, w)


def initial_point(problem: ContinuationProblem, y, lam, args, direction: float = 1.0,
                  options: ContinuationOptions = ContinuationOptions()) -> PathPoint:
    """The path point at a solution (y, λ) with the tangent heading towards increasing λ
    (``direction`` = +1) or decreasing λ (−1)."""
    y = jnp.asarray(y)
    lam = jnp.asarray(lam, y.dtype)
    ty, tlam = tangent_at(problem, y, lam, args, jnp.zeros_like(y),
                          jnp.asarray(float(np.sign(direction)), y.dtype), options)
    return PathPoint(y, lam, ty, tlam)


def _merit(problem, y, lam, args, point, ds, options):
    w = options.y_weight
    r = problem.residual(y, lam, args)
    n = w**2 * jnp.vdot(point.ty, y - point.y) + point.tlam * (lam - point.lam) - ds
    scale = problem.residual_scale(args)
    res, con = jnp.linalg.norm(r) / scale, jnp.abs(n) / jnp.abs(ds)
    return res**2 + con**2, res, con, r, n


def corrector_init(problem: ContinuationProblem, point: PathPoint, ds, args,
                   options: ContinuationOptions = ContinuationOptions()) -> CorrectorState:
    """Predictor: (y, λ) + ds·t, shortened to ``safety`` × the feasible fraction if needed."""
    dy = ds * point.ty
    a = jnp.inf if problem.max_step is None else problem.max_step(point.y, dy, args)
    a = jnp.minimum(1.0, options.safety * a)
    y, lam = point.y + a * dy, point.lam + a * ds * point.tlam
    _, res, con, r, _ = _merit(problem, y, lam, args, point, ds, options)
    finite = jnp.all(jnp.isfinite(r))
    status = jnp.where(finite, CorrectorStatus.RUNNING, CorrectorStatus.NONFINITE)
    zero = jnp.zeros((), jnp.int32)
    return CorrectorState(y, lam, res, con, zero, status.astype(jnp.int32), zero)


def corrector_step(problem: ContinuationProblem, state: CorrectorState, point: PathPoint, ds,
                   args, options: ContinuationOptions = ContinuationOptions()) -> CorrectorState:
    """One Newton iteration on the augmented system (module doc, item 2)."""
    w = options.y_weight
    y, lam = state.y, state.lam
    phi0, _, _, r, n = _merit(problem, y, lam, args, point, ds, options)
    J = problem.jacobian(y, lam, args)
    rhs = jnp.stack([-r, -problem.residual_lam(y, lam, args)], axis=1)
    sol = problem.linear_solve(J, rhs)
    a = _proj(problem, y, sol[:, 0], args)
    b = _proj(problem, y, sol[:, 1], args)
    dlam = -(n + w**2 * jnp.vdot(point.ty, a)) / (point.tlam + w**2 * jnp.vdot(point.ty, b))
    dy = a + dlam * b
    good = jnp.all(jnp.isfinite(dy)) & jnp.isfinite(dlam)
    dy = jnp.where(good, dy, 0.0)
    dlam = jnp.where(good, dlam, 0.0)

    amax = jnp.inf if problem.max_step is None else problem.max_step(y, dy, args)
    alpha0 = jnp.minimum(1.0, options.safety * amax)

    def phi(alpha):
        return _merit(problem, y + alpha * dy, lam + alpha * dlam, args, point, ds, options)[0]

    def ok(alpha, f):
        return jnp.isfinite(f) & (f <= (1.0 - 2.0 * options.armijo * alpha) * phi0) & (alpha > 0)

    def body(c):
        alpha, _, k = c
        alpha = 0.5 * alpha
        return alpha, phi(alpha), k + 1

    alpha, f, k = jax.lax.while_loop(
        lambda c: (~ok(c[0], c[1])) & (c[2] < options.max_backtracks), body,
        (alpha0, phi(alpha0), jnp.zeros((), jnp.int32)))
    accepted = ok(alpha, f) & good
    y_new = jnp.where(accepted, y + alpha * dy, y)
    lam_new = jnp.where(accepted, lam + alpha * dlam, lam)
    _, res, con, r_new, _ = _merit(problem, y_new, lam_new, args, point, ds, options)
    it = state.iteration + 1
    refresh = (jnp.zeros((), bool) if problem.refresh is None
               else problem.refresh(y_new, args))
    S = CorrectorStatus
    status = jnp.where(
        ~good | ~jnp.all(jnp.isfinite(r_new)), S.NONFINITE,
        jnp.where(~accepted, S.LINE_SEARCH_FAILED,
                  jnp.where((res <= options.rtol) & (con <= options.rtol), S.CONVERGED,
                            jnp.where(refresh, S.NEEDS_REFRESH,
                                      jnp.where(it >= options.max_iterations,
                                                S.MAX_ITERATIONS, S.RUNNING)))))
    return CorrectorState(y_new, lam_new, res, con, it, status.astype(jnp.int32),
                          state.n_backtracks + k)


def corrector_solve(problem, state: CorrectorState, point: PathPoint, ds, args,
                    options: ContinuationOptions = ContinuationOptions()) -> CorrectorState:
    """Iterate :func:`corrector_step` until the status is no longer RUNNING (jit/vmap)."""
    state = state._replace(status=jnp.where(state.status == CorrectorStatus.NEEDS_REFRESH,
                                            CorrectorStatus.RUNNING, state.status))
    return jax.lax.while_loop(
        lambda s: s.status == CorrectorStatus.RUNNING,
        lambda s: corrector_step(problem, s, point, ds, args, options), state)


def step(problem: ContinuationProblem, point: PathPoint, ds, args,
         options: ContinuationOptions = ContinuationOptions(), state: CorrectorState | None = None):
    """One continuation step (predictor, corrector, new tangent); pure, jit-compilable.

    ``state``: resume a corrector interrupted by NEEDS_REFRESH (None: start at the predictor).
    Returns (new PathPoint, CorrectorState); the point is meaningful only when the state's
    status is CONVERGED."""
    if state is None:
        state = corrector_init(problem, point, ds, args, options)
    state = corrector_solve(problem, state, point, ds, args, options)
    ty, tlam = tangent_at(problem, state.y, state.lam, args, point.ty, point.tlam, options)
    return PathPoint(state.y, state.lam, ty, tlam), state


def switch_branch(problem: ContinuationProblem, y_b, lam_b, mode, eps, args,
                  options: ContinuationOptions = ContinuationOptions(), step_fn=None):
    """A first point on the branch that bifurcates from (y_b, λ_b) along ``mode`` (pure y).

    The bifurcating branch leaves (y_b, λ_b) tangent to (φ, 0) for a symmetric (pitchfork)
    bifurcation, and near it for a transcritical one. One corrector solve on the hyperplane
    w²·φ̂·(y − y_b) = eps (φ̂ = φ/(w|φ|)) lands on it: the primary branch crosses that
    hyperplane only far away (its tangent is orthogonal to φ at the bifurcation). ``eps`` is
    the metric distance; its sign picks one of the two halves of a pitchfork.

    Returns (PathPoint with its tangent oriented away from the bifurcation, CorrectorState)."""
    w = options.y_weight
    y_b = jnp.asarray(y_b)
    phi = jnp.asarray(mode).reshape(y_b.shape)
    phi = phi / (w * jnp.linalg.norm(phi))
    lam_b = jnp.asarray(lam_b, y_b.dtype)
    base = PathPoint(y_b, lam_b, phi, jnp.zeros((), y_b.dtype))
    if step_fn is None:
        new, state = step(problem, base, eps, args, options)
    else:
        new, state = step_fn(base, eps, args, None)
    sign = jnp.sign(eps)
    # orient the new tangent away from the bifurcation point
    return new._replace(ty=jnp.where(sign * w**2 * jnp.vdot(new.ty, phi) < 0, -new.ty, new.ty),
                        tlam=jnp.where(sign * w**2 * jnp.vdot(new.ty, phi) < 0, -new.tlam,
                                       new.tlam)), state


def save_point(file, point: PathPoint) -> None:
    """Write a path point (y, λ and the unit tangent) to an ``.npz`` file, written to a temporary
    name first and renamed, so that a killed run never leaves a half-written file."""
    from ..io import atomic_write

    with atomic_write(file, "path", suffix=".npz") as tmp:
        np.savez(tmp, y=np.asarray(point.y), lam=np.asarray(point.lam),
                 ty=np.asarray(point.ty), tlam=np.asarray(point.tlam))


def load_point(file) -> PathPoint:
    """Read a point written by :func:`save_point` (resume a run from it with
    :func:`continue_path` or ``tube.follow(start=...)``)."""
    with np.load(file) as d:
        missing = {"y", "lam", "ty", "tlam"} - set(d.files)
        if missing:
            raise ValueError(f"{file}: not a saved path point (missing {sorted(missing)})")
        return PathPoint(jnp.asarray(d["y"]), jnp.asarray(d["lam"]), jnp.asarray(d["ty"]),
                         jnp.asarray(d["tlam"]))


# ---------------------------------------------------------------------------- driver
@dataclass
class Fold:
    """A limit point of λ along the path (t_λ = 0), located by bisection in s."""

    lam: float
    s: float
    y: np.ndarray
    kind: str  # "max" (λ increases, then decreases) or "min"


@dataclass
class ContinuationPath:
    """Accepted points of a continuation run, and how it ended."""

    lam: list = field(default_factory=list)
    s: list = field(default_factory=list)  # arc length at each point
    tlam: list = field(default_factory=list)
    ds: list = field(default_factory=list)  # step that reached each point (0 for the first)
    iterations: list = field(default_factory=list)
    residual: list = field(default_factory=list)
    jump: list = field(default_factory=list)  # ‖Δ(y, λ)‖ (metric) from the previous point
    states: list = field(default_factory=list)
    folds: list = field(default_factory=list)
    last: PathPoint | None = None
    rejected: int = 0
    status: str = "running"
    message: str = ""
    wall_time_s: float = 0.0


def continue_path(problem: ContinuationProblem, point: PathPoint, args, *, ds: float,
                  ds_min: float, ds_max: float, max_steps: int = 1000,
                  stop: Callable[[PathPoint], str | None] | None = None,
                  options: ContinuationOptions = ContinuationOptions(),
                  step_fn: Callable | None = None, refresh_args: Callable | None = None,
                  on_accept: Callable[[PathPoint, Any, "ContinuationPath"], Any] | None = None,
                  locate_folds: bool = True, fold_tol: float = 1e-10,
                  max_jump: float = 3.0, min_cos: float = 0.5, easy_iterations: int = 4,
                  progress: Callable[[str], None] | None = None,
                  keep_states: bool = True) -> ContinuationPath:
    """Follow the path from ``point`` in steps of arc length ds (adaptive, in [ds_min, ds_max]).

    A step is accepted when the corrector converges, the distance to the previous point is at
    most ``max_jump``·ds (metric of the module doc; a larger one means the corrector fell onto
    another branch) and the tangents make an angle with cosine ≥ ``min_cos``. Otherwise ds is
    halved; the run fails when ds would fall below ds_min. After a step that took at most
    ``easy_iterations`` corrector iterations, ds grows by 1.5 (up to ds_max).

    ``stop(point)`` returns a reason string to end the run (e.g. λ ≥ λ_max), else None.
    ``step_fn(point, ds, args, state)``: a jitted :func:`step` (default: jit here).
    ``refresh_args(y, args)``: rebuild args around y when the corrector asks (NEEDS_REFRESH).
    ``on_accept(point, args, path)`` is called for every accepted point, after its entries
    (λ, s, iterations, …) are appended to ``path``; its return values are kept in
    ``path.states`` (default: y as NumPy). Folds (sign change of t_λ) are located by
    bisection of the step length to |t_λ| ≤ fold_tol (or 40 halvings).
    """
    t0 = time.perf_counter()
    if not (0 < ds_min <= ds <= ds_max):
        raise ValueError(f"need 0 < ds_min <= ds <= ds_max; got {ds_min}, {ds}, {ds_max}")
    if step_fn is None:
        step_fn = jax.jit(lambda p, h, a, s: step(problem, p, h, a, options, s))
    w = options.y_weight
    path = ContinuationPath()

    def keep(pt, a):
        rec = on_accept(pt, a, path) if on_accept is not None else np.asarray(pt.y)
        if keep_states or not path.states:
            path.states.append(rec)
        else:
            path.states[-1] = rec

    def solve_step(pt, h, a):
        state = None
        for _ in range(200):
            new, state = step_fn(pt, h, a, state)
            if int(state.status) != CorrectorStatus.NEEDS_REFRESH:
                return new, state, a
            a = refresh_args(state.y, a)  # then resume the same corrector (same hyperplane)
        return new, state, a

    def record(pt, state, h, jump, s):
        path.lam.append(float(pt.lam))
        path.s.append(float(s))
        path.tlam.append(float(pt.tlam))
        path.ds.append(float(h))
        path.iterations.append(int(state.iteration) if state is not None else 0)
        path.residual.append(float(state.residual) if state is not None else float("nan"))
        path.jump.append(float(jump))

    record(point, None, 0.0, 0.0, 0.0)
    keep(point, args)
    s, h, pt = 0.0, float(ds), point
    path.last = pt
    for _ in range(max_steps):
        reason = stop(pt) if stop is not None else None
        if reason:
            path.status, path.message = "stopped", reason
            break
        new, state, args_new = solve_step(pt, h, args)
        ok = int(state.status) == CorrectorStatus.CONVERGED
        why = corrector_message(state.status)
        if ok:
            jump = math.sqrt(w**2 * float(jnp.vdot(new.y - pt.y, new.y - pt.y))
                             + float(new.lam - pt.lam) ** 2)
            cos = w**2 * float(jnp.vdot(new.ty, pt.ty)) + float(new.tlam * pt.tlam)
            finite = math.isfinite(cos) and math.isfinite(float(new.tlam))
            if not finite:
                ok, why = False, "the tangent at the new point is not finite"
            elif jump > max_jump * h:
                ok, why = False, f"jump {jump:.3g} > {max_jump}·ds"
            elif cos < min_cos:
                ok, why = False, f"tangent turned (cos {cos:.3f} < {min_cos})"
        if not ok:
            path.rejected += 1
            h *= 0.5
            if progress is not None:
                progress(f"  step rejected ({why}); ds -> {h:.3g}")
            if h < ds_min:
                path.status = "failed"
                path.message = f"ds fell below ds_min={ds_min} at λ={float(pt.lam):.6g}: {why}"
                break
            continue
        args = args_new
        if locate_folds and np.sign(float(new.tlam)) != np.sign(float(pt.tlam)):
            path.folds.append(_bisect_fold(solve_step, pt, h, args, s, fold_tol))
            if progress is not None:
                f = path.folds[-1]
                progress(f"  fold ({f.kind}) at λ={f.lam:.8g}")
        s += h
        record(new, state, h, jump, s)
        keep(new, args)
        if progress is not None:
            progress(f"s={s:.5g}  λ={float(new.lam):.6f}  t_λ={float(new.tlam):+.3f}  "
                     f"corrector={int(state.iteration)}  ds={h:.3g}")
        pt = new
        path.last = pt
        if int(state.iteration) <= easy_iterations:
            h = min(ds_max, 1.5 * h)
    else:
        path.status, path.message = "stopped", f"max_steps={max_steps} reached"
    path.wall_time_s = time.perf_counter() - t0
    return path


def _bisect_fold(solve_step, pt, h, args, s, tol, max_halvings=40) -> Fold:
    """Bisect the step length in (0, h) for the zero of t_λ (pt and the step of length h have
    opposite signs of t_λ)."""
    lo, hi = 0.0, h
    s_lo = float(pt.tlam)
    best = pt
    for _ in range(max_halvings):
        mid = 0.5 * (lo + hi)
        new, state, _ = solve_step(pt, mid, args)
        if int(state.status) != CorrectorStatus.CONVERGED:
            break
        best = new
        t = float(new.tlam)
        if abs(t) <= tol:
            break
        if np.sign(t) == np.sign(s_lo):
            lo = mid
        else:
            hi = mid
    kind = "max" if s_lo > 0 else "min"
    return Fold(lam=float(best.lam), s=s + 0.5 * (lo + hi), y=np.asarray(best.y), kind=kind)
