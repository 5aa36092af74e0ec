"""Load-step strategies: how one step of a growth path is solved, extrapolated, bounded and
recorded, for the wall-only tube (:class:`WallSteps`) and the tube with self-contact
(:class:`ContactSteps`).

A strategy holds configuration only. What a path must remember between steps (the last
accepted g, whether a step since then ran out of its Newton budget) is a :class:`StepMemory`
value that the driver passes in and gets back.

The protocol (duck-typed; the drivers call nothing else):

- ``solve(memory, y0, params, g) -> (state, extra, memory)``: one load step from y0;
- ``tangent(y, params, g, extra) -> (2N,)``: dy/dg at an accepted state;
- ``predictor_max_step(y, dy, params) -> float``: the predictor's step bound;
- ``record(memory, y, params, g, extra) -> (dict, memory)``: per-state records;
- ``progress_suffix(path) -> str``: text appended to a progress line;
- ``continuation_args(y, params)``, ``refresh_args(y, args)``, ``continuation_extra(args)``,
  ``stability_operators(y, params, g, args) -> (H, n_total)``: the arc-length driver's hooks.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable

import jax.numpy as jnp

from ..solvers.newton import NewtonStatus

__all__ = ["StepMemory", "RateOptions", "SnapOptions", "WallSteps", "ContactSteps"]


@dataclasses.dataclass(frozen=True)
class StepMemory:
    """Per-path state of the stepping: the last accepted g and state (None before the first
    state), the one before it (a rate-dependent step's inertial term), the first g, and
    whether a load step since the last acceptance used its whole Newton budget."""

    g_accepted: float | None = None
    ran_out: bool = False
    y_accepted: Any = None
    g_before: float | None = None
    y_before: Any = None
    g_first: float | None = None

    def accepted(self, g: float, y=None) -> "StepMemory":
        return StepMemory(g_accepted=float(g), ran_out=False, y_accepted=y,
                          g_before=self.g_accepted, y_before=self.y_accepted,
                          g_first=float(g) if self.g_first is None else self.g_first)


@dataclasses.dataclass(frozen=True)
class RateOptions:
    """Growth in time: each load step minimises an incremental potential.

    Growth runs at a constant rate ġ, so a step g_{k−1} → g_k lasts Δt = Δg/ġ, and the state
    y_k minimises

        E(y; g_k) + (η/2Δt) ‖y − y_{k−1}‖²_M  [+ (ρ/2Δt²) ‖y − y_{k−1} − Δt v_{k−1}‖²_M],

    M the lumped nodal areas (per unknown), v_{k−1} = (y_{k−1} − y_{k−2})/Δt_{k−1} (backward
    Euler for a viscous drag, and an inertial term where ``inertia``). In units of B and μ,
    with one material time τ = ηB²/μ (= B√(ρ/μ) for the inertial term), the weights are
    η/Δt = μR/Δg and ρ/Δt² = μ(R/Δg)², where the **rate number** R = τġ is the growth
    time's inverse over the material time's: R → 0 is the quasi-static limit. A state's time
    is t/τ = (g − g_first)/R. Past an instability the unstable mode grows on the time
    τ·m/|λ| (λ the Hessian's negative eigenvalue, m the lumped mass of the mode's nodes),
    which can be far shorter than τ: the drag η/Δt regularises a step through a snap only
    where Δg ≪ R (the steps are cut back only where Newton fails).

    Attributes:
        rate: R ≥ 0 (0: quasi-static, no term).
        inertia: add the inertial term (same τ).
    """

    rate: float = 0.0
    inertia: bool = False

    def __post_init__(self):
        if not (math.isfinite(self.rate) and self.rate >= 0):
            raise ValueError(f"rate must be finite and >= 0; got {self.rate}")

    @property
    def active(self) -> bool:
        return self.rate > 0

    def term(self, memory: "StepMemory", g: float, mu: float, mass):
        """(c, y_ref, w) with (c/2) Σ w (y − y_ref)² the step's rate term (the two terms above
        combined into one quadratic, constants dropped), w = M; None when inactive or before
        the first state."""
        if not self.active or memory.y_accepted is None or g <= memory.g_accepted:
            return None
        dg = g - memory.g_accepted
        y1 = jnp.asarray(memory.y_accepted, jnp.float64).ravel()
        c_v, y_ref = mu * self.rate / dg, y1
        if self.inertia and memory.y_before is not None:
            c_i = mu * (self.rate / dg) ** 2
            v = (y1 - jnp.asarray(memory.y_before, jnp.float64).ravel()) / (
                memory.g_accepted - memory.g_before)
            y_ref = (c_v * y1 + c_i * (y1 + dg * v)) / (c_v + c_i)
            c_v = c_v + c_i
        return jnp.asarray(c_v, jnp.float64), y_ref, mass

    def time(self, memory: "StepMemory", g: float):
        """t/τ of the state at g (None when inactive)."""
        if not self.active:
            return None
        g0 = g if memory.g_first is None else memory.g_first
        return (g - g0) / self.rate


@dataclasses.dataclass(frozen=True)
class SnapOptions:
    """When a load step with self-contact is handed to the snap relaxation.

    Attributes:
        snap_dg: a step no larger than this that Newton cannot solve is relaxed at fixed g
            before it is cut; 0: never relax.
        relax_on_budget: a step whose first attempt runs through its whole Newton budget is
            relaxed at once (the branch has most likely ended), whatever its size.
        retry_iterations: Newton budget of the retries of a step that ran out (at a snap every
            halved attempt fails too; a retry that reaches the branch converges well within it).
    """

    snap_dg: float = 1e-3
    relax_on_budget: bool = True
    retry_iterations: int = 300


class WallSteps:
    """Load steps of the wall-only tube: one Newton solve, the tube's tangent, the eager step
    bound (the jitted one differs in the last bits, and past a bifurcation the path follows
    those bits)."""

    def __init__(self, tube):
        self.tube = tube

    def solve(self, memory: StepMemory, y0, params, g):
        return self.tube.solve(y0, params, g=g), None, memory

    def tangent(self, y, params, g, extra):
        return self.tube.tangent(y, g, params)

    def predictor_max_step(self, y, dy, params) -> float:
        return float(self.tube.max_step(y, dy, params))

    def record(self, memory: StepMemory, y, params, g, extra):
        return {}, memory.accepted(g, y)

    def progress_suffix(self, path) -> str:
        return ""

    def continuation_args(self, y, params):
        return (params,)

    def refresh_args(self, y, args):
        return args

    def continuation_extra(self, args):
        return None

    def stability_operators(self, y, params, g, args):
        """(H, n_total): the exact Hessian and its size."""
        return self.tube.hessian(y, params, self.tube.growth(g)), y.shape[0]

    def inertia_args(self, y, params, extra):
        """The args of :meth:`stability_operators` at an accepted state with ``extra``."""
        return (params,)


class ContactSteps(WallSteps):
    """Load steps with self-contact: Newton with candidate rebuilds, and the snap rule — a
    step whose first attempt ran through its whole budget, or a step of at most ``snap_dg``
    that still fails, is relaxed at fixed g from the step's start point (not from where the
    attempt stopped: at a snap its last iterates pile up against a barrier)."""

    def __init__(self, tube, options: SnapOptions = SnapOptions(),
                 relax_progress: Callable[[str], None] | None = None,
                 rate: RateOptions = RateOptions()):
        super().__init__(tube)
        # growth in time resolves a snap itself: no relaxation at fixed g
        self.options = dataclasses.replace(options, snap_dg=0.0, relax_on_budget=False) \
            if rate.active else options
        self.relax_progress = relax_progress
        self.rate = rate

    def solve(self, memory: StepMemory, y0, params, g):
        tube, opts = self.tube, self.options
        retry = memory.ran_out
        cap = min(opts.retry_iterations, tube.options.max_iterations) if retry else None
        rate_term = (self.rate.term(memory, g, float(params.mu), tube.lumped_mass(params))
                     if self.rate.active else None)
        state, contact, rebuilds = tube.solve_contact(
            y0, params, g=g, max_iterations=cap,
            **({} if rate_term is None else {"rate_term": rate_term}))
        ran_out = int(state.status) == NewtonStatus.MAX_ITERATIONS
        memory = dataclasses.replace(memory, ran_out=memory.ran_out or ran_out)
        relaxed = 0
        g_last = memory.g_accepted
        stepped = g_last is not None and g > g_last
        on_budget = ran_out and not retry and opts.relax_on_budget
        small = (int(state.status) != NewtonStatus.CONVERGED and stepped
                 and g - g_last <= opts.snap_dg)
        if opts.snap_dg > 0 and stepped and (on_budget or small):
            spent = int(state.iteration) if on_budget else 0  # counted with the relaxation's
            state, contact, relaxed, total = tube.relax(y0, params, g=g,
                                                        progress=self.relax_progress)
            state = state._replace(iteration=jnp.asarray(spent + total))
        return state, {"contact": contact, "rebuilds": rebuilds, "relaxed": relaxed}, memory

    def tangent(self, y, params, g, extra):
        contact = None if extra is None else extra["contact"]
        return self.tube.contact_tangent(y, g, params, contact)

    def predictor_max_step(self, y, dy, params) -> float:
        return self.tube.predictor_max_step(y, dy, params)

    def record(self, memory: StepMemory, y, params, g, extra):
        rec = self.tube.contact_record(y, extra["contact"], params)
        rec["candidate_rebuilds"] = int(extra["rebuilds"])
        rec["relaxation_steps"] = int(extra.get("relaxed", 0))
        if self.rate.active:
            rec["time"] = self.rate.time(memory, g)
        return rec, memory.accepted(g, y)

    def progress_suffix(self, path) -> str:
        e = path.extra
        return (f"  contacts in/out={e['active_inner_contacts'][-1]}/{e['active_outer_contacts'][-1]}"
                f"  wall gap={e['max_wall_gap'][-1]:.2e}  fold={e['min_groove_angle_deg'][-1]:.0f}°")

    def continuation_args(self, y, params):
        return (params, self.tube.build_contact(y, params))

    def refresh_args(self, y, args):
        return (args[0], self.tube.build_contact(y, args[0]))

    def continuation_extra(self, args):
        return {"contact": args[1], "rebuilds": 0}

    def inertia_args(self, y, params, extra):
        contact = None if extra is None else extra.get("contact")
        if contact is None:
            return self.continuation_args(y, params)
        return (params, contact)

    def stability_operators(self, y, params, g, args):
        """The contact Hessian: its dummy unknowns form a decoupled identity block, which the
        analysis pads in and cuts off."""
        H = self.tube.contact_hessian(y, params, self.tube.growth(g), args[1])
        return H, y.shape[0] + self.tube.n_dummy
