"""Stability of tube states: lowest Hessian eigenvalues against a dense eigensolver, and the
mode number of a mode of known wavenumber."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgrow as jg
from jaxgrow.contact_tube import ContactTube
from jaxgrow.tube.feasibility import rotation_generator


@pytest.mark.parametrize("cls", [jg.ConfinedTube,
                                 pytest.param(ContactTube, marks=pytest.mark.slow)])
def test_lowest_modes_match_dense_eigensolver(cls):
    tube = cls(jg.annulus_mesh(0.6, n_theta=24, n_r=3))
    path = tube.grow(1.05, dg=0.05)
    assert path.status == "converged"
    y = jnp.asarray(path.u[-1].ravel())
    res = tube.lowest_modes(y, 1.05, k=4)
    # dense reference: the Hessian column by column through the same operator, shift removed,
    # rotation projected out
    args = tube.steps().continuation_args(y, tube.params)
    # (jitted: assembled eagerly, the Hessian compiles op by op, ~20 s)
    Hs, n_total = jax.jit(lambda y, a: tube.steps().stability_operators(y, tube.params, 1.05, a))(y, args)
    n_total = int(n_total)
    full = np.zeros((n_total, n_total))
    full[np.asarray(Hs.rows), np.asarray(Hs.cols)] = np.asarray(Hs.values)
    H = full[: y.size, : y.size] - 1e-10 * tube.params.kappa * np.eye(y.size)
    rot = np.array(rotation_generator(y, tube.params.X))
    rot /= np.linalg.norm(rot)
    P = np.eye(y.size) - np.outer(rot, rot)
    ev = np.linalg.eigvalsh(P @ H @ P)
    ev = ev[np.argsort(np.abs(ev))][1:5]  # drop the projected rotation (0)
    np.testing.assert_allclose(np.asarray(res.values), ev, rtol=1e-7)
    # and H is symmetric (autodiff Hessian assembled correctly)
    assert np.max(np.abs(H - H.T)) <= 1e-12 * np.max(np.abs(H))


def test_mode_number_of_a_pure_fourier_mode():
    mesh = jg.annulus_mesh(0.6, n_theta=64, n_r=4)
    tube = jg.ConfinedTube(mesh)
    X = mesh.nodes
    th = np.arctan2(X[:, 1], X[:, 0])
    for n in (1, 7, 19):
        v = (np.cos(n * th + 0.3))[:, None] * X / np.linalg.norm(X, axis=1)[:, None]
        assert tube.mode_number(v.ravel()) == n


def test_thin_tube_fold_two_detectors_agree():
    """A thin confined tube (A/B = 0.9, small random imperfection, coarse mesh) reaches a fold
    of g (a limit point where the wall-supported state stops existing). Two independent
    detectors: the sign change of dg/ds (located by bisection to |dg/ds| ≤ 1e-10) and the
    lowest Hessian eigenvalue crossing zero. At the bisected fold state the lowest eigenvalue
    must vanish (relative to its value on the stable path) and the count of negative
    eigenvalues goes 0 → 1 over the fold step."""
    mesh = jg.annulus_mesh(0.9, n_theta=48, n_r=6).with_imperfection(0.01, seed=0)
    tube = jg.ConfinedTube(mesh, linear_solver="pardiso")
    path = tube.follow(2.2, ds=0.05, ds_max=0.1, stability=2,
                       stop=lambda pt: "past the fold" if float(pt.tlam) < 0 else None)
    assert path.message == "past the fold", path.message
    assert len(path.folds) == 1 and path.folds[0]["kind"] == "max"
    g_fold = path.folds[0]["g"]
    assert path.g[-2] < g_fold and path.g[-1] < g_fold  # the fold is the largest g reached
    neg = path.extra["n_negative"]
    assert neg[-1] == 1 and all(n == 0 for n in neg[:-1])
    lam_fold = float(tube.lowest_modes(path.fold_states[0].ravel(), g_fold, k=1).values[0])
    lam_stable = float(path.extra["lowest_eigenvalues"][0][0])
    # the corrector's Jacobian carries the diagonal shift ε = 1e-10 κ, so the bisection finds
    # the zero of λ + ε: |λ| ≈ ε = 3e-6 here, i.e. 3e-4 of λ on the stable path (in g: since
    # λ ~ c·√(g_fold − g) with c ≈ 0.9, the offset is (ε/c)² ~ 1e-11)
    shift = 1e-10 * tube.params.kappa
    assert abs(lam_fold + shift) <= 1e-5 * abs(lam_stable)
    assert abs(lam_fold) <= 1e-3 * abs(lam_stable)
    # a third detector, from the factorizations alone (no eigen-solve): the LDLᵀ inertia of
    # every point equals the eigen-solver's count, and its one change is over the fold's step
    assert path.extra["hessian_negative"] == neg
    (change,) = path.inertia_changes
    assert change["kind"] == "fold"
    assert (change["negative_before"], change["negative_after"]) == (0, 1)
    assert change["g_before"] < g_fold and change["g_after"] < g_fold
    assert change["arclength_before"] < path.folds[0]["arclength"] < change["arclength_after"]


def test_thin_tube_fold_from_the_inertia_alone():
    """The same run with no fold bisection and no eigenvalues: the fold is reported from the
    change of the factorization's negative count, between the same two points."""
    mesh = jg.annulus_mesh(0.9, n_theta=48, n_r=6).with_imperfection(0.01, seed=0)
    tube = jg.ConfinedTube(mesh, linear_solver="pardiso")
    path = tube.follow(2.2, ds=0.05, ds_max=0.1, locate_folds=False,
                       stop=lambda pt: "past the fold" if float(pt.tlam) < 0 else None)
    assert path.message == "past the fold" and path.folds == []
    (change,) = path.inertia_changes
    assert change["kind"] == "fold" and change["negative_after"] == change["negative_before"] + 1
    tg = path.extra["tangent_g"]
    assert tg[-2] > 0 > tg[-1]  # the step over which dg/ds changed sign
    assert (change["g_before"], change["g_after"]) == (path.g[-2], path.g[-1])


@pytest.mark.slow
def test_thin_tube_snap_back_is_followed_without_a_jump():
    """Past its first folds the thin tube (A/B = 0.9, 48×6, 0.01 h imperfection, no
    self-contact) snaps back: g falls from a fold at 1.97106 to one at 1.94519 (measured; the
    first fold's g is asserted to 1e-4 as a pin of that earlier output)
    while the inner surface buckles further. Arc-length continuation follows that stretch
    point by point. The bound stated: no two consecutive accepted states differ by more than
    0.01 B at any node, while the states at the two ends of the snap-back differ by more than
    three times that (0.035 B measured); every state on it is an equilibrium (residual from a
    fresh autodiff gradient), and a valid configuration by the independent geometric checker
    (no inverted triangle, no crossing of the boundary, inside the wall), so the stretch needs
    no self-contact."""
    import jax

    from jaxgrow.check import check_mesh_state

    mesh = jg.annulus_mesh(0.9, n_theta=48, n_r=6).with_imperfection(0.01, seed=0)
    tube = jg.ConfinedTube(mesh)
    seen = {}

    def stop(pt):  # after the fold near 1.971, once g is back down by 0.02
        g = float(pt.lam)
        seen["top"] = max(seen.get("top", 0.0), g)
        return "snapped back" if seen["top"] > 1.96 and g < seen["top"] - 0.02 else None

    path = tube.follow(2.3, ds=0.05, ds_max=0.1, max_steps=120, stop=stop)
    assert path.message == "snapped back", path.message
    g = np.asarray(path.g)
    top = [f for f in path.folds if f["kind"] == "max" and f["g"] > 1.96]
    assert top and top[0]["g"] == pytest.approx(1.97106, abs=1e-4)
    i = int(np.argmax(g))
    seg = [np.asarray(u) for u in path.u[i:]]
    steps = [float(np.max(np.linalg.norm(b - a, axis=1))) for a, b in zip(seg[:-1], seg[1:])]
    assert g[i] - g[-1] >= 0.02 and len(steps) >= 5
    assert max(steps) < 0.01
    assert float(np.max(np.linalg.norm(seg[-1] - seg[0], axis=1))) > 3 * 0.01
    for gk, u in zip(g[i:], seg):
        r = jax.grad(tube.energy)(jnp.asarray(u.ravel()), tube.params, tube.growth(gk))
        assert float(jnp.linalg.norm(r) / tube.params.force_scale) < 1e-8
        chk = check_mesh_state(mesh, u, float(tube.params.wall_radius))
        assert chk.valid, (gk, chk.message)


@pytest.mark.slow
def test_bifurcation_on_path_equals_bilateral_wrinkling_onset():
    """Two routes to the first bifurcation of the axisymmetric branch (A/B = 0.6, perfect
    48×6 mesh): arc-length continuation with the exact Hessian (log-barrier wall) and its
    eigenvalue-count bisection, and the Newton-in-g scan of the bilateral-wall Hessian
    (jaxgrow.stability). With the outer surface pressed onto the wall the barrier acts as a
    bilateral support, so the two onsets agree (measured: 1.1745766 and 1.1745768)."""
    from jaxgrow.stability import fe_wrinkling

    tube = jg.ConfinedTube(jg.annulus_mesh(0.6, n_theta=48, n_r=6))
    path = tube.follow(1.18, ds=0.02, ds_max=0.05, stability=4)
    bif = [f for f in path.folds if f["kind"] == "bifurcation"]
    assert bif, path.folds
    fe = fe_wrinkling(0.6, n_theta=48, n_r=6)
    assert bif[0]["g"] == pytest.approx(fe["g_w"], abs=2e-5)
    assert bif[0]["mode"] == fe["mode"]
    assert abs(bif[0]["eigenvalue"]) < 1e-4
    # branch switching from there: the first point off the axisymmetric branch is an
    # equilibrium whose shape carries the critical mode
    y_b, mode = path.fold_states[path.folds.index(bif[0])], path.critical_modes[path.folds.index(bif[0])]
    # (a larger eps converges only linearly: the other member of the cos/sin pair is still
    # nearly neutral there)
    branch = tube.follow(1.18, branch=(y_b, bif[0]["g"], mode, 1e-4), ds=1e-4, ds_max=1e-3,
                         max_steps=3)
    assert branch.g, branch.message
    du = branch.u[0] - y_b
    assert tube.mode_number(du.ravel()) == bif[0]["mode"]


def test_failed_scan_step_past_the_extrapolated_zero_gives_that_zero():
    """The FE scan's fallback where the axisymmetric solve fails just past the onset: the
    linear extrapolation of the last two lowest eigenvalues, accepted only inside the failed
    step (a closed-form check of the line through two points)."""
    import time
    import types

    from jaxgrow.stability import _extrapolated

    tube = types.SimpleNamespace(kappa_rel=3e4)
    scan = [(1.0, 2e-3, 6), (1.001, 1e-3, 6)]
    out = _extrapolated(scan, 1.0025, 64, 8, "alternating", tube, time.perf_counter())
    assert out["g_w"] == pytest.approx(1.002, abs=1e-12) and out["mode"] == 6
    assert out["bracket"] == [1.001, 1.0025] and out["onset_by"] == "extrapolation"
    with pytest.raises(RuntimeError, match="before the lowest eigenvalue reached zero"):
        _extrapolated(scan, 1.0015, 64, 8, "alternating", tube, time.perf_counter())
    with pytest.raises(RuntimeError):
        _extrapolated([(1.0, 1e-3, 6), (1.001, 2e-3, 6)], 1.01, 64, 8, "alternating", tube,
                      time.perf_counter())
