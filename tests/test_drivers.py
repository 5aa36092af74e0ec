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
    assert (rec_memory.g_accepted, rec_memory.ran_out, rec_memory.g_before) == (1.0005, False, 1.0)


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


# ---------------------------------------------------------------- growth in time
def test_rate_term_is_the_incremental_potential_of_viscous_and_inertial_drag():
    """RateOptions.term against its closed form: η/Δt = μR/Δg, and with inertia the two
    quadratics (μR/Δg)‖y − y₁‖² + (μR/Δg)²‖y − y₁ − Δg·v‖² combined into one."""
    from jaxgrow.drivers.strategy import RateOptions, StepMemory

    y0, y1 = np.array([0.0, 1.0]), np.array([0.5, 2.0])
    mem = StepMemory().accepted(1.0, y0).accepted(1.02, y1)
    mass = jnp.array([2.0, 3.0])
    c, y_ref, w = RateOptions(rate=0.1).term(mem, 1.03, 1.5, mass)
    assert abs(float(c) - 1.5 * 0.1 / 0.01) < 1e-12
    np.testing.assert_array_equal(np.asarray(y_ref), y1)
    np.testing.assert_array_equal(np.asarray(w), np.asarray(mass))
    c, y_ref, _ = RateOptions(rate=0.1, inertia=True).term(mem, 1.03, 1.5, mass)
    cv, ci = 1.5 * 10.0, 1.5 * 10.0 ** 2
    v = (y1 - y0) / 0.02
    np.testing.assert_allclose(float(c), cv + ci, rtol=1e-14)
    np.testing.assert_allclose(np.asarray(y_ref), (cv * y1 + ci * (y1 + 0.01 * v)) / (cv + ci),
                               rtol=1e-14)
    # the quadratics' sum minus the combined one is constant in y
    def both(y):
        return cv * np.sum((y - y1) ** 2) + ci * np.sum((y - y1 - 0.01 * v) ** 2)

    def one(y):
        return float(c) * np.sum((y - np.asarray(y_ref)) ** 2)

    ya, yb = np.array([0.3, -0.2]), np.array([-1.0, 4.0])
    assert abs((both(ya) - one(ya)) - (both(yb) - one(yb))) < 1e-9
    assert RateOptions().term(mem, 1.03, 1.5, mass) is None  # quasi-static
    assert RateOptions(rate=0.1).term(StepMemory(), 1.03, 1.5, mass) is None  # first state
    assert abs(RateOptions(rate=0.1).time(mem, 1.03) - 0.3) < 1e-12  # (g − g_first)/R
    with pytest.raises(ValueError, match="rate"):
        RateOptions(rate=-1.0)


@pytest.mark.slow  # ~70 s: three self-contact paths
def test_growth_in_time_tends_to_the_quasi_static_path_linearly_in_the_rate():
    """States grown at rate numbers R = 1e-2 and 1e-3 differ from the quasi-static ones by
    amounts in the ratio ≈ 10 (backward Euler's lag is first order in R); each state's
    time is (g − 1)/R."""
    from jaxgrow.contact_tube import ContactTube

    mesh = jg.annulus_mesh(0.6, 32, 4).with_imperfection(0.01, mode=3)
    ref = ContactTube(mesh).grow(1.04, dg=0.01)
    dev = {}
    for rate in (1e-2, 1e-3):
        path = ContactTube(mesh, rate=rate).grow(1.04, dg=0.01)
        assert path.status == "converged" and path.g == ref.g
        dev[rate] = max(float(np.max(np.abs(a - b))) for a, b in zip(path.u[1:], ref.u[1:]))
        np.testing.assert_allclose(path.extra["time"], (np.asarray(path.g) - 1.0) / rate,
                                   rtol=1e-12, atol=1e-12)
    assert 0 < dev[1e-3] < dev[1e-2] < 1e-2
    assert 7.0 < dev[1e-2] / dev[1e-3] < 13.0


def test_a_path_resumes_from_a_saved_state_of_either_shape():
    """grow(y_start=...) takes a path's (N, 2) ``u`` as well as the (2N,) vector: both resume
    at the same state, and the resumed path ends on the closed-form inner radius; any other
    shape, or a non-finite state, is refused before anything is solved."""
    mesh = jg.annulus_mesh(0.6, n_theta=24, n_r=3)
    tube = jg.ConfinedTube(mesh)
    first = tube.grow(1.04, dg=0.02)
    u = np.asarray(first.u[-1])
    assert u.shape == (mesh.n_nodes, 2)
    ends = [tube.grow(1.08, dg=0.02, g_start=1.04, y_start=y) for y in (u, u.ravel())]
    for path in ends:
        assert path.status == "converged" and path.newton_iterations[0] <= 1
        assert path.inner_radius[-1] == pytest.approx(path.inner_radius_theory[-1], rel=3e-3)
    np.testing.assert_array_equal(np.asarray(ends[0].u[-1]), np.asarray(ends[1].u[-1]))
    with pytest.raises(ValueError, match=r"y_start must have shape \(\d+,\) or \(\d+, 2\)"):
        tube.grow(1.08, g_start=1.04, y_start=u[:-1])
    with pytest.raises(ValueError, match="non-finite"):
        tube.grow(1.08, g_start=1.04, y_start=np.full_like(u, np.nan))
