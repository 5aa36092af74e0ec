"""The path drivers through their own seams: the load-step strategies with a fake tube, the
predictor against its formula, and the load-stepping driver with a strategy that fails on
purpose (no monkeypatching of a tube)."""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

import jaxgrow as jg
from jaxgrow.drivers import grow as grow_driver
from jaxgrow.drivers.path import GrowthPath, PathStatus, SolveFailed
from jaxgrow.drivers.predictor import predict
from jaxgrow.drivers.strategy import ContactSteps, SnapOptions, StepMemory, WallSteps
from jaxgrow.solvers.newton import NewtonOptions, NewtonStatus


@dataclasses.dataclass
class _State:
    y: object
    status: object
    iteration: object

    def _replace(self, **kw):
        return dataclasses.replace(self, **kw)


class _FakeContactTube:
    """solve_contact answers with the statuses it is given, one per call; relax converges."""

    options = NewtonOptions(max_iterations=1000)

    def __init__(self, statuses):
        self.statuses, self.solves, self.relaxes = list(statuses), [], []

    def solve_contact(self, y0, params=None, g=None, max_iterations=None):
        self.solves.append((g, max_iterations))
        status = self.statuses.pop(0)
        return _State(y0, jnp.asarray(status), jnp.asarray(7)), "contact", 2

    def relax(self, y0, params=None, g=None, progress=None):
        self.relaxes.append((g, np.asarray(y0)))
        return _State(y0 + 1.0, jnp.asarray(NewtonStatus.CONVERGED), jnp.asarray(5)), "c2", 3, 11


def test_contact_steps_relax_a_step_that_ran_out_at_once_from_its_start():
    tube = _FakeContactTube([NewtonStatus.MAX_ITERATIONS])
    steps = ContactSteps(tube, SnapOptions(snap_dg=1e-3, relax_on_budget=True))
    y0 = jnp.zeros(4)
    state, extra, memory = steps.solve(StepMemory(g_accepted=1.0), y0, None, 1.01)
    assert tube.relaxes and tube.relaxes[0][0] == 1.01
    np.testing.assert_array_equal(tube.relaxes[0][1], np.zeros(4))  # from the step's start
    assert int(state.status) == NewtonStatus.CONVERGED
    assert int(state.iteration) == 7 + 11  # the run-out attempt counts with the relaxation
    assert extra == {"contact": "c2", "rebuilds": 2, "relaxed": 3}
    assert memory.ran_out and memory.g_accepted == 1.0


def test_contact_steps_retry_with_the_retry_budget_and_relax_only_small_steps():
    tube = _FakeContactTube([NewtonStatus.MAX_ITERATIONS, NewtonStatus.LINE_SEARCH_FAILED,
                             NewtonStatus.LINE_SEARCH_FAILED])
    steps = ContactSteps(tube, SnapOptions(snap_dg=1e-3, relax_on_budget=False,
                                           retry_iterations=300))
    memory = StepMemory(g_accepted=1.0)
    _, _, memory = steps.solve(memory, jnp.zeros(4), None, 1.02)   # runs out: no relaxation
    assert memory.ran_out and not tube.relaxes
    _, _, memory = steps.solve(memory, jnp.zeros(4), None, 1.01)   # a retry, too large a step
    assert tube.solves[1] == (1.01, 300) and not tube.relaxes
    _, _, memory = steps.solve(memory, jnp.zeros(4), None, 1.0005)  # ≤ snap_dg: relaxed
    assert len(tube.relaxes) == 1 and tube.relaxes[0][0] == 1.0005
    rec_memory = memory.accepted(1.0005)
    assert rec_memory == StepMemory(g_accepted=1.0005, ran_out=False)


def test_contact_steps_never_relax_the_first_solve_of_a_path():
    tube = _FakeContactTube([NewtonStatus.MAX_ITERATIONS])
    state, _, memory = ContactSteps(tube).solve(StepMemory(), jnp.zeros(4), None, 1.0)
    assert not tube.relaxes and int(state.status) == NewtonStatus.MAX_ITERATIONS


def test_predictor_is_the_clipped_tangent_step_or_the_secant():
    y, t = jnp.asarray([1.0, 2.0]), jnp.asarray([0.5, -1.0])
    clip = lambda y, dy: 0.5 * dy  # noqa: E731
    bound = lambda y, dy: 2.0  # noqa: E731
    out = predict(y, t, 1.0, 1.1, y, 0.0, False, clip=clip, max_step=bound)
    np.testing.assert_allclose(out, y + min(1.0, 0.9 * 2.0) * 0.5 * 0.1 * t, rtol=1e-15)
    bad = jnp.asarray([np.nan, 0.0])
    y_prev = jnp.asarray([0.8, 2.1])
    out = predict(y, bad, 1.0, 1.1, y_prev, 0.95, True, clip=clip,
                  max_step=lambda y, dy: 0.5)
    np.testing.assert_allclose(out, y + 0.45 * 0.5 * (y - y_prev) * (0.1 / 0.05), rtol=1e-14)
    assert np.array_equal(predict(y, bad, 1.0, 1.1, y, 0.0, False, clip=clip, max_step=bound), y)


class _FailsAbove(WallSteps):
    """The wall-only strategy, except that every step beyond g_fail fails."""

    def __init__(self, tube, g_fail):
        super().__init__(tube)
        self.g_fail = g_fail

    def solve(self, memory, y0, params, g):
        state, extra, memory = super().solve(memory, y0, params, g)
        if g > self.g_fail:
            state = state._replace(status=jnp.asarray(NewtonStatus.LINE_SEARCH_FAILED, jnp.int32))
        return state, extra, memory


def test_grow_cuts_back_then_fails_with_the_reason_or_raises():
    tube = jg.ConfinedTube(jg.annulus_mesh(0.6, 16, 2))
    steps = _FailsAbove(tube, 1.02)
    path = grow_driver.grow(tube, steps, 1.05, dg=0.01, min_dg=1e-3)
    assert path.status == PathStatus.FAILED == "failed"
    np.testing.assert_allclose(path.g, [1.0, 1.01, 1.02])
    # 0.01 → 0.005 → 0.0025 → 0.00125 → 0.000625 < min_dg: four cut-backs
    assert path.cutbacks == 4 and "fell below min_dg=0.001" in path.message
    assert "line search" in path.message.lower()
    with pytest.raises(SolveFailed) as err:
        grow_driver.grow(tube, steps, 1.05, dg=0.01, min_dg=1e-3, throw=True)
    assert isinstance(err.value.path, GrowthPath) and len(err.value.path.g) == 3


def test_path_status_members_carry_messages_and_compare_as_strings():
    for member in PathStatus:
        assert member == member.value and len(member.message) > 20
    assert GrowthPath(status=PathStatus.STOPPED).as_dict()["status"] == "stopped"


def test_follow_reports_a_failed_start_or_raises_it():
    from jaxgrow.drivers import follow as follow_driver

    tube = jg.ConfinedTube(jg.annulus_mesh(0.6, 16, 2))
    steps = _FailsAbove(tube, 0.5)  # even the first solve fails
    path = follow_driver.follow(tube, steps, 1.1)
    assert path.status == PathStatus.FAILED and path.message.startswith("initial solve at g=1.0")
    with pytest.raises(SolveFailed, match="initial solve"):
        follow_driver.follow(tube, steps, 1.1, throw=True)
