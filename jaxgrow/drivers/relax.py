"""Newton with candidate-list rebuilds, and the proximal-point relaxation of a snap.

Both loops run in Python around one compiled Newton program and see the contact problem only
through a :class:`ContactSystem` (duck-typed), so they can be driven by a fake in tests:

- ``build(y) -> contact``: the candidate list around y (outside jit);
- ``newton(y0, contact, c, y_ref, options) -> NewtonState``: minimise E(y) + (c/2)|y − y_ref|²
  from y0 with that list (c = 0: the plain problem);
- ``options``: the tube's :class:`~jaxgrow.solvers.newton.NewtonOptions`;
- ``diagonal(y, contact) -> (n,)``: the Hessian's real diagonal at y (sets the proximal scale).
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import jax.numpy as jnp

from ..solvers.newton import NewtonStatus

__all__ = ["RelaxOptions", "solve_contact", "relax"]


@dataclasses.dataclass(frozen=True)
class RelaxOptions:
    """Tuning of the snap relaxation (an inexact proximal-point method); each field's reason
    stands above it."""

    #: starting proximal weight c, relative to the median Hessian diagonal (the median: a node
    #: jammed against a barrier has a diagonal ~1/d² that would swamp a mean)
    c0_rel: float = 1e-3
    #: most outer iterations
    max_outer: int = 1000
    #: most Newton iterations in all (a snap that needs more is not converging)
    max_iterations: int = 30000
    #: a plain Newton probe from y_k every this many outer iterations
    probe_every: int = 4
    #: Newton budget of a probe (a quick test whether y_k is near an equilibrium, not a solve)
    probe_iterations: int = 40
    #: a subproblem converged within this many iterations was easy: c shrinks
    easy_iterations: int = 8
    #: factor on c after an easy subproblem
    shrink: float = 0.25
    #: factor on c after an unfinished one
    grow: float = 2.0
    #: below this times the proximal scale c is negligible and every outer iteration probes
    negligible_c: float = 1e-9
    #: an outer iteration moving y by less than this times (|y| + 1) has stalled; two in a
    #: row (iterates jammed against a barrier) end the relaxation
    stall_rtol: float = 1e-10
    #: relative residual of the subproblems (only the probe decides convergence; tighter
    #: subproblems stall in the flat valleys after a snap)
    prox_rtol: float = 1e-6
    #: scaled residual above which subproblems take the PSD-projected Hessian first (while a
    #: snap travels, exact-Hessian steps are cut to α ~ 1e-3)
    prox_psd_rtol: float = 1.0


def solve_contact(system, y0, max_iterations: int, max_refresh: int = 500):
    """Newton solve with candidate rebuilds; returns (state, contact, n_rebuilds).

    ``max_iterations`` bounds the iterations of the whole solve, all rebuilds together (each
    resumed solve gets what is left); a solve that stops at NEEDS_REFRESH is resumed from its
    last iterate with a list rebuilt there."""
    zero = jnp.zeros((), jnp.float64)
    y = jnp.asarray(y0, jnp.float64)
    total_it = 0
    for k in range(max_refresh):
        contact = system.build(y)
        state = system.newton(y, contact, zero, jnp.zeros_like(y),
                              system.options._replace(max_iterations=max_iterations - total_it))
        total_it += int(state.iteration)
        if int(state.status) != NewtonStatus.NEEDS_REFRESH:
            return state._replace(iteration=jnp.asarray(total_it)), contact, k
        if total_it >= max_iterations:  # the budget is for the whole solve
            status = jnp.asarray(NewtonStatus.MAX_ITERATIONS, jnp.int32)
            return state._replace(iteration=jnp.asarray(total_it), status=status), contact, k
        y = state.y
    return state._replace(iteration=jnp.asarray(total_it)), contact, max_refresh


def relax(system, y0, g: float, options: RelaxOptions = RelaxOptions(),
          progress: Callable[[str], None] | None = None):
    """Proximal-point relaxation at fixed g, for snaps (a crease nucleating, a lobe detaching).

    Each outer iteration minimises E(y) + (c/2)|y − y_k|² by Newton from y_k: the proximal
    term adds c to the Hessian's diagonal, so the subproblem is well conditioned and its
    minimiser lies close to y_k even where E has no nearby minimum; E decreases monotonically
    along the y_k (the progress of an unfinished subproblem is kept, since every accepted
    iterate lowers E). c starts at ``c0_rel`` × the median Hessian diagonal, shrinks after an
    easy subproblem and grows after an unfinished one. Every ``probe_every``-th outer
    iteration, and once c is negligible, a plain Newton probe from y_k tests whether y_k is
    near an equilibrium — except right after a subproblem that stopped at NEEDS_REFRESH (the
    iterates are still travelling, and the probe would fail). Stops when a probe converges,
    or gives up when two outer iterations in a row do not move.

    Returns (state, contact, n_outer, total Newton iterations); check ``state.status``."""
    o = options
    sub_opts = system.options._replace(rtol=max(system.options.rtol, o.prox_rtol),
                                       psd_rtol=min(system.options.psd_rtol, o.prox_psd_rtol))
    y = jnp.asarray(y0, jnp.float64)
    contact = system.build(y)
    c_scale = float(jnp.median(system.diagonal(y, contact)))
    c = o.c0_rel * c_scale
    total, stalled, travelling = 0, 0, False
    for k in range(o.max_outer):
        contact = system.build(y)
        if (c < o.negligible_c * c_scale or k % o.probe_every == o.probe_every - 1) \
                and not travelling:
            # the probe's list is built around ITS last iterate: keep it out of ``contact``
            state, probe_contact, _ = solve_contact(system, y, o.probe_iterations)
            total += int(state.iteration)
            if int(state.status) == NewtonStatus.CONVERGED:
                return state, probe_contact, k, total
        st = system.newton(y, contact, jnp.asarray(c, jnp.float64), y, sub_opts)
        it = int(st.iteration)
        total += it
        travelling = int(st.status) == NewtonStatus.NEEDS_REFRESH
        moved = float(jnp.linalg.norm(st.y - y))
        if progress is not None:
            progress(f"relax g={g:.5f} outer={k} c={c:.3e} newton={it} "
                     f"status={NewtonStatus(int(st.status)).name} energy={float(st.f):.10e} "
                     f"|y-y_k|={moved:.2e}")
        if int(st.status) != NewtonStatus.NONFINITE and bool(jnp.isfinite(st.f)):
            y = st.y
        stalled = stalled + 1 if moved <= o.stall_rtol * (float(jnp.linalg.norm(y)) + 1.0) else 0
        if stalled >= 2:  # jammed against a barrier: more iterations will not help
            break
        if int(st.status) == NewtonStatus.CONVERGED and it <= o.easy_iterations:
            c *= o.shrink
        elif int(st.status) not in (NewtonStatus.CONVERGED, NewtonStatus.NEEDS_REFRESH):
            c *= o.grow
        if total > o.max_iterations:
            break
    state, contact, _ = solve_contact(system, y, system.options.max_iterations)
    return state, contact, o.max_outer, total + int(state.iteration)
