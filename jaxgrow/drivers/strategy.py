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
from typing import Callable

import jax.numpy as jnp

from ..solvers.newton import NewtonStatus

__all__ = ["StepMemory", "SnapOptions", "WallSteps", "ContactSteps"]


@dataclasses.dataclass(frozen=True)
class StepMemory:
    """Per-path state of the stepping: the last accepted g (None before the first state) and
    whether a load step since then used its whole Newton budget."""

    g_accepted: float | None = None
    ran_out: bool = False

    def accepted(self, g: float) -> "StepMemory":
        return StepMemory(g_accepted=float(g), ran_out=False)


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
        return {}, memory.accepted(g)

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
                 relax_progress: Callable[[str], None] | None = None):
        super().__init__(tube)
        self.options = options
        self.relax_progress = relax_progress

    def solve(self, memory: StepMemory, y0, params, g):
        tube, opts = self.tube, self.options
        retry = memory.ran_out
        cap = min(opts.retry_iterations, tube.options.max_iterations) if retry else None
        state, contact, rebuilds = tube.solve_contact(y0, params, g=g, max_iterations=cap)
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
        return rec, memory.accepted(g)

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
