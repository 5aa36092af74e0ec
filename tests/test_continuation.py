"""Pseudo-arc-length continuation on problems with closed-form folds."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrow.solvers.continuation import (ContinuationOptions, ContinuationProblem,
                                          CorrectorStatus, continue_path, initial_point, step)


def dense_problem(energy, **kw):
    """R = ∂E/∂y for an energy E(y, λ) of a few DOFs, with dense linear algebra."""
    residual = jax.grad(energy)
    return ContinuationProblem(
        residual=lambda y, lam, a: residual(y, lam),
        jacobian=lambda y, lam, a: jax.hessian(energy)(y, lam),
        residual_lam=lambda y, lam, a: jax.jacfwd(residual, argnums=1)(y, lam),
        linear_solve=jnp.linalg.solve,
        residual_scale=lambda a: 1.0,
        **kw,
    )


def cubic_energy(y, lam):
    """E = u⁴/4 − u²/2 − λu: R = u³ − u − λ, folds at u = ∓1/√3, λ = ±2/(3√3)."""
    u = y[0]
    return u**4 / 4 - u**2 / 2 - lam * u


def test_scalar_fold_both_folds_located():
    prob = dense_problem(cubic_energy)
    u0 = -1.5
    pt = initial_point(prob, jnp.array([u0]), u0**3 - u0, None, direction=+1.0)
    path = continue_path(prob, pt, None, ds=0.05, ds_min=1e-6, ds_max=0.1, max_steps=400,
                         stop=lambda p: "u > 1.5" if float(p.y[0]) > 1.5 else None)
    assert path.status == "stopped" and path.message == "u > 1.5"
    lam_f = 2.0 / (3.0 * math.sqrt(3.0))
    assert [f.kind for f in path.folds] == ["max", "min"]
    assert path.folds[0].lam == pytest.approx(lam_f, abs=1e-9)
    assert path.folds[1].lam == pytest.approx(-lam_f, abs=1e-9)
    assert path.folds[0].y[0] == pytest.approx(-1 / math.sqrt(3), abs=1e-4)
    assert path.folds[1].y[0] == pytest.approx(1 / math.sqrt(3), abs=1e-4)
    # every accepted point lies on the curve λ = u³ − u, and s increases by ≈ the metric step
    u = np.array([float(y[0]) for y in path.states])
    np.testing.assert_allclose(np.asarray(path.lam), u**3 - u, atol=1e-9)
    # the path went back in λ between the folds (snap-back followed, not jumped)
    lam = np.asarray(path.lam)
    assert np.any(np.diff(lam) < 0) and np.all(np.asarray(path.jump) <= 3.0 * np.asarray(path.ds) + 1e-12)
    assert np.all(np.diff(u) > 0)  # u is monotone along this path: no jump back


def truss_energy(y, P, EA=1.0, a=1.0, H=0.4):
    """Two-bar shallow truss (von Mises truss), Green strain, apex (x, z), vertical load P
    (downwards): E = Σ ½·EA·L·ε² + P·z with ε = (ℓ² − L²)/(2L²), bars from (∓a, 0)."""
    x, z = y[0], y[1]
    L2 = a**2 + H**2
    L = jnp.sqrt(L2)
    e1 = ((x + a) ** 2 + z**2 - L2) / (2 * L2)
    e2 = ((x - a) ** 2 + z**2 - L2) / (2 * L2)
    return 0.5 * EA * L * (e1**2 + e2**2) + P * z


def test_truss_snap_through_limit_loads():
    """P(z) = EA·z(H² − z²)/L³ on the symmetric path: limit loads ±2EA·H³/(3√3·L³) at
    z = ±H/√3 (closed form)."""
    H, a = 0.4, 1.0
    prob = dense_problem(truss_energy)
    pt = initial_point(prob, jnp.array([0.0, H]), 0.0, None, direction=+1.0)
    # R is the load balance itself, so λ is as accurate as the residual tolerance
    opts = ContinuationOptions(rtol=1e-13)
    path = continue_path(prob, pt, None, ds=0.02, ds_min=1e-7, ds_max=0.05, max_steps=500,
                         options=opts,
                         stop=lambda p: "through" if float(p.y[1]) < -1.2 * H else None)
    assert path.status == "stopped", path.message
    L3 = (a**2 + H**2) ** 1.5
    p_lim = 2 * H**3 / (3 * math.sqrt(3) * L3)
    assert [f.kind for f in path.folds] == ["max", "min"]
    assert path.folds[0].lam == pytest.approx(p_lim, rel=1e-9)
    assert path.folds[1].lam == pytest.approx(-p_lim, rel=1e-9)
    assert path.folds[0].y[1] == pytest.approx(H / math.sqrt(3), abs=1e-4)
    z = np.array([float(y[1]) for y in path.states])
    x = np.array([float(y[0]) for y in path.states])
    np.testing.assert_allclose(path.lam, z * (H**2 - z**2) / L3, atol=1e-9)
    np.testing.assert_allclose(x, 0.0, atol=1e-9)


def test_corrector_reuses_one_factorisation_for_both_solves():
    """The bordered corrector calls linear_solve once per iteration with a (n, 2) rhs."""
    calls = []

    def solve(J, rhs):
        calls.append(rhs.shape)
        return jnp.linalg.solve(J, rhs)

    prob = dense_problem(truss_energy)._replace(linear_solve=solve)
    pt = initial_point(prob, jnp.array([0.0, 0.4]), 0.0, None)
    calls.clear()
    new, state = step(prob, pt, 0.01, None)
    assert int(state.status) == CorrectorStatus.CONVERGED
    n_it = int(state.iteration)
    # corrector iterations (traced once by while_loop: one (2, 2) call) + the tangent (2,)
    assert (2, 2) in calls and all(c in {(2, 2), (2,)} for c in calls)
    assert n_it >= 1
    # the arc-length constraint holds at the new point
    w = ContinuationOptions().y_weight
    dn = w**2 * float(jnp.vdot(pt.ty, new.y - pt.y)) + float(pt.tlam * (new.lam - pt.lam))
    assert dn == pytest.approx(0.01, rel=1e-9)


def test_feasibility_cap_keeps_iterates_inside():
    """With max_step forbidding z < 0.1 the predictor and corrector never cross it; the path
    stops being followable there (ds shrinks to ds_min) instead of stepping through."""
    seen = []

    def max_step(y, p, a):
        # largest α with z + α p_z ≥ 0.1
        return jnp.where(p[1] < 0, (y[1] - 0.1) / -p[1], jnp.inf)

    prob = dense_problem(truss_energy, max_step=max_step)
    pt = initial_point(prob, jnp.array([0.0, 0.4]), 0.0, None)
    path = continue_path(prob, pt, None, ds=0.05, ds_min=1e-4, ds_max=0.1, max_steps=300,
                         on_accept=lambda p, a, _: seen.append(float(p.y[1])) or float(p.y[1]))
    assert path.status == "failed"
    assert min(seen) > 0.1


def pitchfork_energy(y, lam):
    """E = ½(1 − λ)x² + x⁴/4 + ½z² − λz: primary branch (0, λ), supercritical pitchfork at
    λ = 1 with the branch x² = λ − 1, z = λ."""
    x, z = y[0], y[1]
    return 0.5 * (1 - lam) * x**2 + x**4 / 4 + 0.5 * z**2 - lam * z


def test_branch_switching_at_a_pitchfork():
    from jaxgrow.solvers.continuation import switch_branch

    prob = dense_problem(pitchfork_energy)
    opts = ContinuationOptions(rtol=1e-12)
    # the primary branch passes λ = 1 without a fold: H = diag(1 − λ, 1) becomes singular
    pt = initial_point(prob, jnp.array([0.0, 0.5]), 0.5, None, options=opts)
    path = continue_path(prob, pt, None, ds=0.1, ds_min=1e-6, ds_max=0.2, options=opts,
                         stop=lambda p: "λ > 1.5" if float(p.lam) > 1.5 else None)
    assert path.folds == [] and np.allclose([float(y[0]) for y in path.states], 0.0)
    for sign in (+1.0, -1.0):
        new, state = switch_branch(prob, jnp.array([0.0, 1.0]), 1.0, jnp.array([1.0, 0.0]),
                                   sign * 0.05, None, opts)
        assert int(state.status) == CorrectorStatus.CONVERGED
        assert float(new.y[0]) == pytest.approx(sign * 0.05, rel=1e-9)
        branch = continue_path(prob, new, None, ds=0.05, ds_min=1e-6, ds_max=0.1, options=opts,
                               stop=lambda p: "λ > 2" if float(p.lam) > 2 else None)
        x = np.array([float(y[0]) for y in branch.states])
        lam = np.asarray(branch.lam)
        np.testing.assert_allclose(x**2, lam - 1.0, atol=1e-10)  # the bifurcated branch
        assert np.all(sign * x > 0) and lam[-1] > 2  # it went away from the bifurcation


# ---------------------------------------------------------------------------- on the tube
def test_tube_follow_matches_newton_and_closed_form():
    """Arc-length points of the axisymmetric path are equilibria: a Newton solve at the same g
    from elsewhere lands on the same state, and a/B follows the closed form; g increases
    monotonically (no fold on this path) and every step's metric jump is ≤ 3 ds."""
    import jaxgrow as jg
    from jaxgrow import theory
    from jaxgrow.solvers.newton import NewtonStatus

    tube = jg.ConfinedTube(jg.annulus_mesh(0.6, n_theta=48, n_r=6))
    path = tube.follow(1.1, ds=0.02, ds_max=0.04)
    assert path.status == "converged" and path.message.startswith("reached g_max")
    g = np.asarray(path.g)
    assert g[-1] >= 1.1 and np.all(np.diff(g) > 0) and path.folds == []
    jumps, s = np.asarray(path.extra["step_jump"]), np.asarray(path.extra["arclength"])
    assert np.all(jumps[1:] <= 3.0 * np.diff(s) + 1e-12)
    err = np.abs(np.asarray(path.inner_radius) / theory.inner_radius(g, 0.6) - 1.0)
    assert err.max() < 1e-3  # measured 2.6e-4 (compressibility and the barrier's gap)
    for k in (len(g) // 2, len(g) - 1):
        st = tube.solve(tube.initial_displacement(), g=g[k])
        assert int(st.status) == NewtonStatus.CONVERGED
        y = path.u[k].ravel()
        assert np.linalg.norm(np.asarray(st.y) - y) <= 1e-6 * np.linalg.norm(y)


def test_resume_from_a_saved_point_gives_the_same_folds(tmp_path):
    """A run stopped after 12 steps, saved to disk (atomically), loaded and resumed finds the
    same folds as an uninterrupted run."""
    from jaxgrow.solvers.continuation import load_point, save_point

    prob = dense_problem(cubic_energy)
    u0 = -1.5
    stop = lambda p: "u > 1.5" if float(p.y[0]) > 1.5 else None  # noqa: E731
    kw = dict(ds=0.05, ds_min=1e-6, ds_max=0.1, stop=stop)
    pt = initial_point(prob, jnp.array([u0]), u0**3 - u0, None)
    whole = continue_path(prob, pt, None, max_steps=400, **kw)
    first = continue_path(prob, pt, None, max_steps=12, **kw)
    assert first.message.startswith("max_steps")
    save_point(tmp_path / "point.npz", first.last)
    assert [p.name for p in tmp_path.iterdir()] == ["point.npz"]  # no temporary left behind
    rest = continue_path(prob, load_point(tmp_path / "point.npz"), None, max_steps=400, **kw)
    folds = [f.lam for f in first.folds + rest.folds]
    np.testing.assert_allclose(folds, [f.lam for f in whole.folds], atol=1e-9)
    assert rest.message == whole.message
    with pytest.raises(ValueError, match="not a saved path point"):
        np.savez(tmp_path / "other.npz", y=np.zeros(1))
        load_point(tmp_path / "other.npz")


def test_tube_follow_resumes_from_last_point():
    import jaxgrow as jg
    from jaxgrow import theory

    tube = jg.ConfinedTube(jg.annulus_mesh(0.6, n_theta=32, n_r=4))
    a = tube.follow(1.2, ds=0.02, max_steps=3)
    assert a.status == "stopped" and a.last_point is not None
    b = tube.follow(1.06, ds=0.02, start=a.last_point)
    assert b.status == "converged" and b.g[0] == pytest.approx(a.g[-1], abs=1e-14)
    np.testing.assert_allclose(b.u[0], a.u[-1], atol=1e-14)
    g = np.asarray(b.g)
    assert g[-1] >= 1.06 and np.all(np.diff(g) > 0)
    err = np.abs(np.asarray(b.inner_radius) / theory.inner_radius(g, 0.6) - 1)
    assert err.max() < 1e-3  # measured 1.5e-4
