"""Self-contact: point–edge barrier, CCD step bounds, candidate pairs (jaxgrow.self_contact).

The ipctk comparisons need the IPC Toolkit Python bindings (``ipctk``, a ``test`` extra); they
are skipped when it is not installed, the closed-form and finite-difference checks are not.
"""

import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrow import contact
from jaxgrow import self_contact as sc

# Jitted once per function on a single pair (one compile each; eager dispatch compiles every
# primitive per shape, which is slow on the CPU); batches are Python loops over these.


def _flat_barrier(z, dhat, kappa):
    return sc.pair_barrier(z[0:2], z[2:4], z[4:6], dhat, kappa)


def _flat_dist(z):
    return sc.point_edge_distance_sq(z[0:2], z[2:4], z[4:6])


def _flat_toi(z, dz):
    return sc.point_edge_time_of_impact(z[0:2], dz[0:2], z[2:4], dz[2:4], z[4:6], dz[4:6])


def _flat_max_step(z, dz, safety, t_max):
    return sc.pair_max_step(z[0:2], dz[0:2], z[2:4], dz[2:4], z[4:6], dz[4:6], safety, t_max)


_JIT = {name: jax.jit(f) for name, f in {
    "d2": _flat_dist, "d2_grad": jax.grad(_flat_dist), "d2_hess": jax.hessian(_flat_dist),
    "E": _flat_barrier, "E_grad": jax.grad(_flat_barrier), "E_hess": jax.hessian(_flat_barrier),
    "toi": _flat_toi, "max_step": _flat_max_step}.items()}


def _batched(name):
    f = _JIT[name]

    def run(Z, *args):
        return np.array([np.asarray(f(jnp.asarray(zi), *args)) for zi in np.atleast_2d(Z)])

    return run


dist_sq_flat, dist_grad, dist_hess = _batched("d2"), _batched("d2_grad"), _batched("d2_hess")
energy, energy_grad, energy_hess = _batched("E"), _batched("E_grad"), _batched("E_hess")


def dist_sq(p, e0, e1):
    return dist_sq_flat(np.concatenate([np.atleast_2d(p), np.atleast_2d(e0), np.atleast_2d(e1)], 1))


def toi_v(z, dz):
    return np.array([float(_JIT["toi"](jnp.asarray(a), jnp.asarray(b)))
                     for a, b in zip(np.atleast_2d(z), np.atleast_2d(dz))])


def max_step_v(z, dz, safety=0.9, t_max=1.0):
    return np.array([float(_JIT["max_step"](jnp.asarray(a), jnp.asarray(b), safety, t_max))
                     for a, b in zip(np.atleast_2d(z), np.atleast_2d(dz))])


max_step_pairs = jax.jit(sc.max_step_pairs)

REGIMES = ("e0", "e1", "line")


def random_configs(rng, n_per_regime, dhat):
    """(n, 6) flat [p, e0, e1] with 0 < d < d̂, n_per_regime in each distance regime."""
    out, regimes = [], []
    for regime in REGIMES:
        for _ in range(n_per_regime):
            e0 = rng.uniform(-1, 1, 2)
            phi = rng.uniform(0, 2 * np.pi)
            length = rng.uniform(0.3, 2.0)
            t = np.array([np.cos(phi), np.sin(phi)])
            n = np.array([-t[1], t[0]])
            e1 = e0 + length * t
            d = rng.uniform(0.05, 0.95) * dhat
            th = rng.uniform(-1.3, 1.3)
            if regime == "e0":
                p = e0 + d * (-np.cos(th) * t + np.sin(th) * n)
            elif regime == "e1":
                p = e1 + d * (np.cos(th) * t + np.sin(th) * n)
            else:
                p = e0 + rng.uniform(0.05, 0.95) * length * t + rng.choice([-1, 1]) * d * n
            out.append(np.concatenate([p, e0, e1]))
            regimes.append(regime)
    return np.array(out), regimes


def closest_point(p, e0, e1):
    u = e1 - e0
    s = np.clip(np.dot(p - e0, u) / np.dot(u, u), 0.0, 1.0)
    return e0 + s * u


def np_dist_sq(P, A, B):
    """Independent squared point–segment distance (clamped projection), vectorised."""
    u, w = B - A, P - A
    s = np.clip(np.sum(w * u, -1) / np.sum(u * u, -1), 0.0, 1.0)
    return np.sum((w - s[..., None] * u) ** 2, -1)


def rel_err(a, b):
    return float(np.linalg.norm(np.ravel(a) - np.ravel(b)) / np.linalg.norm(np.ravel(b)))


# ----------------------------------------------------------------------- distance, barrier


def test_distance_closed_form_all_regimes():
    rng = np.random.default_rng(0)
    z, regimes = random_configs(rng, 10, 0.3)
    d2 = np.asarray(dist_sq(z[:, 0:2], z[:, 2:4], z[:, 4:6]))
    g = np.asarray(dist_grad(z))
    for zi, d2i, gi in zip(z, d2, g):
        p, e0, e1 = zi[0:2], zi[2:4], zi[4:6]
        c = closest_point(p, e0, e1)
        assert d2i == pytest.approx(np.sum((p - c) ** 2), rel=1e-11)
        # ∇_p d² = 2(p − c) for every regime; translation invariance: Σ over nodes = 0
        np.testing.assert_allclose(gi[0:2], 2 * (p - c), rtol=1e-9, atol=1e-14)
        np.testing.assert_allclose(gi[0:2] + gi[2:4] + gi[4:6], 0.0, atol=1e-12)


def test_distance_is_c1_across_regime_boundaries():
    e0, e1 = np.array([0.2, -0.1]), np.array([1.4, 0.5])
    u = e1 - e0
    n = np.array([-u[1], u[0]]) / np.linalg.norm(u)
    for s in (0.0, 1.0):
        for eps in (1e-7, 1e-9):
            pts = [e0 + (s + sgn * eps) * u + 0.05 * n for sgn in (-1, 1)]
            z = np.array([np.concatenate([p, e0, e1]) for p in pts])
            v = np.asarray(dist_sq(z[:, 0:2], z[:, 2:4], z[:, 4:6]))
            g = np.asarray(dist_grad(z))
            assert abs(v[0] - v[1]) < 10 * eps
            assert np.max(np.abs(g[0] - g[1])) < 100 * eps


def test_distance_and_barrier_nan_safe_on_degenerate_inputs():
    cases = np.array([
        [0.3, 0.2, 0.0, 0.0, 0.0, 0.0],  # zero-length edge
        [0.5, 0.0, 0.0, 0.0, 1.0, 0.0],  # point on the segment (d = 0)
        [0.0, 0.0, 0.0, 0.0, 1.0, 0.0],  # point on e0
        [1.0, 0.0, 0.0, 0.0, 1.0, 0.0],  # point on e1
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],  # everything coincides
        [0.5, 5.0, 0.0, 0.0, 1.0, 0.0],  # far beyond d̂
        [0.5, 0.01, 0.0, 0.0, 1.0, 0.0],  # exactly at d̂
    ])
    for f in (dist_grad, dist_hess):
        assert np.all(np.isfinite(np.asarray(f(cases))))
    for f in (energy_grad, energy_hess):
        assert np.all(np.isfinite(np.asarray(f(cases, 0.01, 3.0))))
    e = np.asarray(energy(cases, 0.01, 3.0))
    assert np.all(np.isposinf(e[1:5])) and e[5] == 0.0 and e[6] == 0.0
    np.testing.assert_array_equal(np.asarray(energy_grad(cases, 0.01, 3.0))[1:], 0.0)


def test_barrier_closed_form_and_sign():
    rng = np.random.default_rng(1)
    dhat, kappa = 0.05, 2.5
    z, _ = random_configs(rng, 6, dhat)
    d2 = np.array([np.sum((zi[0:2] - closest_point(zi[0:2], zi[2:4], zi[4:6])) ** 2) for zi in z])
    x, xh = d2, dhat**2
    expected = -kappa * (x - xh) ** 2 * np.log(x / xh)
    np.testing.assert_allclose(energy(z, dhat, kappa), expected, rtol=1e-9)
    assert np.all(expected > 0)
    # the barrier pushes the point away from the edge: −∇_p E points along p − c
    g = np.asarray(energy_grad(z, dhat, kappa))
    for zi, gi in zip(z, g):
        assert np.dot(-gi[0:2], zi[0:2] - closest_point(zi[0:2], zi[2:4], zi[4:6])) > 0


def test_barrier_finite_differences():
    assert jnp.zeros(()).dtype == jnp.float64  # central differences below need float64
    rng = np.random.default_rng(2)
    dhat, kappa = 0.2, 1.7
    z, _ = random_configs(rng, 5, dhat)
    g = np.asarray(energy_grad(z, dhat, kappa))
    H = np.asarray(energy_hess(z, dhat, kappa))
    h = 1e-6
    for zi, gi, Hi in zip(z, g, H):
        v = rng.standard_normal(6)
        v /= np.linalg.norm(v)
        ep, em = np.asarray(energy(np.stack([zi + h * v, zi - h * v]), dhat, kappa))
        assert (ep - em) / (2 * h) == pytest.approx(gi @ v, rel=1e-6, abs=1e-10)
        gp, gm = np.asarray(energy_grad(np.stack([zi + h * v, zi - h * v]), dhat, kappa))
        np.testing.assert_allclose((gp - gm) / (2 * h), Hi @ v, rtol=1e-5, atol=1e-6 * np.abs(Hi).max())


def test_barrier_vmap_matches_loop():
    rng = np.random.default_rng(3)
    z, _ = random_configs(rng, 3, 0.1)
    vmapped = jax.jit(jax.vmap(sc.pair_barrier, in_axes=(0, 0, 0, None, None)))
    batch = vmapped(z[:, 0:2], z[:, 2:4], z[:, 4:6], 0.1, 2.0)
    np.testing.assert_allclose(batch, energy(z, 0.1, 2.0), rtol=1e-14)


def test_parameters_and_mapping_to_the_wall_barrier():
    mu, ell = 2.0, 0.04
    dhat, kappa = sc.pair_barrier_parameters(mu, ell, dhat_rel=1e-3, stiffness_rel=0.1)
    assert dhat == pytest.approx(4e-5, rel=1e-15)
    assert kappa == pytest.approx(0.1 * mu / (2 * dhat**3), rel=1e-15)
    dhat_w, kappa_w = contact.wall_barrier_parameters(mu, ell, dhat_rel=1e-3, stiffness_rel=0.1)
    assert dhat_w == dhat and kappa == pytest.approx(kappa_w / (2 * dhat**2), rel=1e-14)

    # force on a point at height d above a long edge: κ b(d²; d̂²) vs the wall's κ_w b(d; d̂)
    @jax.jit
    def self_force(d):
        return -jax.grad(lambda h: sc.pair_barrier(jnp.array([0.0, h]), jnp.array([-1.0, 0.0]),
                                                   jnp.array([1.0, 0.0]), dhat, kappa))(d)

    @jax.jit
    def wall_force(d):
        return -kappa_w * jax.grad(contact.ipc_barrier)(d, dhat)

    for rel in (1e-2, 1e-4, 1e-6):
        d = jnp.asarray(rel * dhat)
        ratio = float(self_force(d) / wall_force(d))
        assert ratio == pytest.approx(1.0, abs=20 * rel * (1 + abs(np.log(rel))))
        traction = 0.1 * mu * dhat / float(d)  # stiffness_rel·μ·d̂/d
        assert float(self_force(d)) == pytest.approx(traction, rel=30 * rel * (1 + abs(np.log(rel))))

    # equilibrium gap under a contact pressure p (one pair per unit boundary length)
    for p in (50.0, 500.0):
        lo, hi = 1e-16, dhat
        for _ in range(200):
            mid = np.sqrt(lo * hi)
            lo, hi = (mid, hi) if float(self_force(jnp.asarray(mid))) > p else (lo, mid)
        gap = np.sqrt(lo * hi)
        assert gap == pytest.approx(0.1 * (mu / p) * dhat, rel=0.1)

    with pytest.raises(ValueError, match="dhat_rel"):
        sc.pair_barrier_parameters(1.0, 0.1, dhat_rel=1.5)
    with pytest.raises(ValueError, match="edge_length"):
        sc.pair_barrier_parameters(1.0, -0.1)


# ------------------------------------------------------------------------------ ipctk


def _ipctk_reference(ipctk, zi, dhat, kappa):
    p, e0, e1 = zi[0:2].copy(), zi[2:4].copy(), zi[4:6].copy()
    d2 = ipctk.point_edge_distance(p, e0, e1)
    g2 = np.asarray(ipctk.point_edge_distance_gradient(p, e0, e1)).ravel()
    H2 = np.asarray(ipctk.point_edge_distance_hessian(p, e0, e1))
    b = ipctk.barrier(d2, dhat**2)
    b1 = ipctk.barrier_first_derivative(d2, dhat**2)
    b11 = ipctk.barrier_second_derivative(d2, dhat**2)
    return d2, g2, H2, kappa * b, kappa * b1 * g2, kappa * (b11 * np.outer(g2, g2) + b1 * H2)


@pytest.mark.parametrize("dhat", [0.3, 1e-3])
def test_matches_ipctk_distance_and_barrier(dhat):
    import ipctk  # the reference implementation, from the test extra
    rng = np.random.default_rng(4)
    kappa = 3.7
    z, regimes = random_configs(rng, 8, dhat)
    types = {"e0": ipctk.PointEdgeDistanceType.P_E0, "e1": ipctk.PointEdgeDistanceType.P_E1,
             "line": ipctk.PointEdgeDistanceType.P_E}
    d2 = np.asarray(dist_sq(z[:, 0:2], z[:, 2:4], z[:, 4:6]))
    g2, H2 = np.asarray(dist_grad(z)), np.asarray(dist_hess(z))
    E, G, H = (np.asarray(f(z, dhat, kappa)) for f in (energy, energy_grad, energy_hess))
    worst = np.zeros(6)
    for i, (zi, regime) in enumerate(zip(z, regimes)):
        assert ipctk.point_edge_distance_type(zi[0:2], zi[2:4], zi[4:6]) == types[regime]
        ref = _ipctk_reference(ipctk, zi, dhat, kappa)
        assert 0 < ref[0] < dhat**2
        errs = [abs(d2[i] - ref[0]) / ref[0], rel_err(g2[i], ref[1]), rel_err(H2[i], ref[2]),
                abs(E[i] - ref[3]) / ref[3], rel_err(G[i], ref[4]), rel_err(H[i], ref[5])]
        worst = np.maximum(worst, errs)
    print("max relative errors d², ∇d², ∇²d², E, ∇E, ∇²E:", worst)
    assert np.all(worst < 1e-8), worst


def test_matches_ipctk_barrier_potential():
    """End to end: ipctk.BarrierPotential(dhat, stiffness=κ) on a 3-vertex collision mesh."""
    import ipctk  # the reference implementation, from the test extra
    rng = np.random.default_rng(5)
    dhat, kappa = 0.1, 11.0
    z, _ = random_configs(rng, 4, dhat)
    E, G, H = (np.asarray(f(z, dhat, kappa)) for f in (energy, energy_grad, energy_hess))
    potential = ipctk.BarrierPotential(dhat, kappa)
    for i, zi in enumerate(z):
        V = np.asfortranarray(zi.reshape(3, 2))
        mesh = ipctk.CollisionMesh(V, np.array([[1, 2]]))
        collisions = ipctk.NormalCollisions()
        collisions.build(mesh, V, dhat)
        assert len(collisions) == 1
        assert potential(collisions, mesh, V) == pytest.approx(E[i], rel=1e-8)
        assert rel_err(G[i], np.asarray(potential.gradient(collisions, mesh, V))) < 1e-8
        assert rel_err(H[i], potential.hessian(collisions, mesh, V).toarray()) < 1e-8


def test_time_of_impact_matches_ipctk_ccd():
    import ipctk  # the reference implementation, from the test extra
    rng = np.random.default_rng(6)
    z = rng.uniform(-1, 1, (60, 6))
    dz = 1.5 * rng.standard_normal((60, 6))
    t = toi_v(z, dz)
    hits = 0
    for zi, dzi, ti in zip(z, dz, t):
        z1 = zi + dzi
        hit, t_ref = ipctk.inexact_point_edge_ccd_2D(zi[0:2], zi[2:4], zi[4:6],
                                                     z1[0:2], z1[2:4], z1[4:6], 1.0)
        assert hit == (ti <= 1.0)
        if hit:
            hits += 1
            assert ti == pytest.approx(t_ref, rel=1e-9, abs=1e-12)
    assert hits >= 10


# -------------------------------------------------------------------------------- CCD


def _cross_np(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def brute_force_toi(z, dz, t_hi, n_grid=20001):
    """First t in (0, t_hi] at which the point is on the segment: sign changes of the signed
    area cross(e1 − e0, p − e0) on a dense grid, bisected, kept if the projection is inside."""
    ts = np.linspace(0.0, t_hi, n_grid)
    X = z[None] + ts[:, None] * dz[None]

    def area(Xt):
        return _cross_np(Xt[..., 4:6] - Xt[..., 2:4], Xt[..., 0:2] - Xt[..., 2:4])

    f = area(X)
    for k in np.nonzero(np.sign(f[1:]) != np.sign(f[:-1]))[0]:
        lo, hi = ts[k], ts[k + 1]
        flo = area(z + lo * dz)
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            fm = area(z + mid * dz)
            if np.sign(fm) == np.sign(flo):
                lo, flo = mid, fm
            else:
                hi = mid
            if hi - lo <= 1e-16 * hi:
                break
        t = 0.5 * (lo + hi)
        Xt = z + t * dz
        u, w = Xt[4:6] - Xt[2:4], Xt[0:2] - Xt[2:4]
        s = np.dot(w, u) / np.dot(u, u)
        if 0.0 <= s <= 1.0:
            return t
    return np.inf


def test_time_of_impact_matches_brute_force():
    rng = np.random.default_rng(7)
    n = 60
    z = rng.uniform(-1, 1, (n, 6))
    dz = rng.standard_normal((n, 6))
    t = np.asarray(toi_v(z, dz))
    hits = second_root = 0
    for zi, dzi, ti in zip(z, dz, t):
        ref = brute_force_toi(zi, dzi, 6.0)
        if np.isinf(ref):
            assert ti > 6.0
        else:
            hits += 1
            assert ti == pytest.approx(ref, rel=1e-9)
            # was an earlier zero of the signed area (beside the segment) skipped?
            ts = np.linspace(0.0, ref * (1 - 1e-6), 4001)
            X = zi[None] + ts[:, None] * dzi[None]
            f = _cross_np(X[:, 4:6] - X[:, 2:4], X[:, 0:2] - X[:, 2:4])
            second_root += bool(np.any(np.sign(f[1:]) != np.sign(f[:-1])))
    assert hits >= 10
    assert second_root >= 1  # the second root of the quadratic was needed at least once


def test_time_of_impact_special_cases():
    def toi(p, dp, e0=(0.0, 0.0), de0=(0.0, 0.0), e1=(1.0, 0.0), de1=(0.0, 0.0)):
        z = np.concatenate([p, e0, e1]).astype(float)
        dz = np.concatenate([dp, de0, de1]).astype(float)
        return float(toi_v(z, dz)[0])

    assert toi((0.5, 0.1), (0.0, -0.4)) == pytest.approx(0.25, rel=1e-14)  # straight down
    assert toi((0.5, 0.1), (1.0, -0.4)) == pytest.approx(0.25, rel=1e-14)  # oblique, hits at x=0.75
    assert toi((1.5, 0.1), (0.0, -0.4)) == np.inf  # passes beside e1
    assert toi((0.5, 0.1), (3.0, 0.0)) == np.inf  # parallel to the edge, off its line
    assert toi((0.5, 0.1), (0.0, 0.4)) == np.inf  # moving away
    assert toi((0.5, 0.0), (0.0, 1.0)) == 0.0  # already touching
    # the edge moves onto a static point (translation) and rotates onto it (a ≠ 0 ⇒ quadratic)
    assert toi((0.5, 0.3), (0, 0), de0=(0.0, 0.6), de1=(0.0, 0.6)) == pytest.approx(0.5, rel=1e-14)
    # e1 rises: line through (0,0) and (1, t); point (0.5, 0.25) reached at t = 0.5 (linear, a = 0)
    assert toi((0.5, 0.25), (0, 0), de1=(0.0, 1.0)) == pytest.approx(0.5, rel=1e-14)
    # point and e1 both move: cross((1, t), (0.5 − t, 0.3)) = 0.3 − t(0.5 − t) has no real root
    assert toi((0.5, 0.3), (-1.0, 0.0), de1=(0.0, 1.0)) == np.inf
    # ... but with height 0.05: t² − 0.5t + 0.05 = 0 → t = (0.5 − √0.05)/2
    t_exact = (0.5 - np.sqrt(0.05)) / 2
    assert toi((0.5, 0.05), (-1.0, 0.0), de1=(0.0, 1.0)) == pytest.approx(t_exact, rel=1e-12)
    # collinear motion along the edge's own line: enters at e0 after 1.0/0.5 = 2
    assert toi((-1.0, 0.0), (0.5, 0.0)) == pytest.approx(2.0, rel=1e-14)
    assert toi((2.0, 0.0), (-0.25, 0.0)) == pytest.approx(4.0, rel=1e-14)  # enters at e1
    assert toi((-1.0, 0.0), (-0.5, 0.0)) == np.inf  # moving away along the line
    # within round-off of the line (1e-15 above it): treated as collinear, enters at e0 at t = 2
    # (the exact quadratic has no positive root: it would never touch, but pass 1e-15 above)
    assert toi((-1.0, 1e-15), (0.5, 0.0)) == pytest.approx(2.0, rel=1e-14)
    assert toi((-1.0, 0.0), (0.0, 0.0), de0=(-0.5, 0.0)) == pytest.approx(2.0, rel=1e-14)  # e0 comes
    # collinear, the whole configuration rotating rigidly (linearised): stays outside
    z = np.array([-1.0, 0.0, 0.0, 0.0, 1.0, 0.0])
    om = np.array([[0.0, -1.0], [1.0, 0.0]])
    dz = (z.reshape(3, 2) @ om.T).ravel()
    assert float(toi_v(z, dz)[0]) == np.inf
    # tangential touch: the point grazes the rotating line — a double root is not missed
    # cross((1, t), (0.5 − t, h)) = h − 0.5 t + t²: double root t = 1/4 at h = 1/16
    assert toi((0.5, 1 / 16), (-1.0, 0.0), de1=(0.0, 1.0)) == pytest.approx(0.25, rel=1e-6)


@pytest.mark.parametrize("scale", [1e-3, 1e-6, 1e-9, 1e3])
def test_time_of_impact_scales_inversely_with_step(scale):
    rng = np.random.default_rng(8)
    z = rng.uniform(-1, 1, (30, 6))
    dz = rng.standard_normal((30, 6))
    t1 = np.asarray(toi_v(z, dz))
    ts = np.asarray(toi_v(z, scale * dz))
    finite = np.isfinite(t1)
    assert finite.sum() >= 5
    np.testing.assert_array_equal(np.isfinite(ts), finite)
    np.testing.assert_allclose(ts[finite] * scale, t1[finite], rtol=1e-9)


def segments_intersect(a, b, c, d):
    """Independent closed-segment intersection test [a, b] ∩ [c, d] ≠ ∅ (orientations)."""
    def orient(p, q, r):
        return np.sign(_cross_np(q - p, r - p))

    def on(p, q, r):  # r on [p, q] given collinear
        return min(p[0], q[0]) <= r[0] <= max(p[0], q[0]) and min(p[1], q[1]) <= r[1] <= max(p[1], q[1])

    o1, o2, o3, o4 = orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b)
    if o1 != o2 and o3 != o4:
        return True
    return ((o1 == 0 and on(a, b, c)) or (o2 == 0 and on(a, b, d)) or (o3 == 0 and on(c, d, a))
            or (o4 == 0 and on(c, d, b)))


def test_huge_step_is_capped_before_the_crossing():
    """A point just above an edge, a step that would carry it far below: the CCD cap stops it."""
    p = np.array([0.4, 1e-4])
    e0, e1 = np.array([0.0, 0.0]), np.array([1.0, 0.0])
    dp = np.array([0.2, -50.0])  # ends 50 below the edge, passing through it
    zero = np.zeros(2)
    # uncapped: the swept path of the point crosses the (static) edge, and the signed area flips
    # sign at t = 1 with the crossing inside the segment
    assert segments_intersect(p, p + dp, e0, e1)
    assert np.sign(_cross_np(e1 - e0, p - e0)) != np.sign(_cross_np(e1 - e0, p + dp - e0))
    t_cross = p[1] / -dp[1]
    assert 0 < (p + t_cross * dp)[0] < 1
    alpha = float(max_step_v(np.concatenate([p, e0, e1]), np.concatenate([dp, zero, zero]), 0.9, 1.0)[0])
    assert 0 < alpha < 1
    assert alpha == pytest.approx(0.9 * t_cross, rel=1e-12)
    q = p + alpha * dp
    assert not segments_intersect(p, q, e0, e1)
    assert np.sign(_cross_np(e1 - e0, q - e0)) == np.sign(_cross_np(e1 - e0, p - e0))
    d_at = float(dist_sq(q[None], e0[None], e1[None])[0])
    assert d_at > 0 and np.sqrt(d_at) == pytest.approx(0.1 * p[1], rel=1e-9)


def test_huge_step_on_two_polylines():
    """A wavy strip pushed through a flat one by a step 100× the gap: capped, no crossing."""
    rng = np.random.default_rng(9)
    n = 21
    xs = np.linspace(0, 1, n)
    bottom = np.stack([xs, np.zeros(n)], 1)
    top = np.stack([xs + 0.01 * rng.uniform(-1, 1, n), 0.02 + 0.005 * np.sin(9 * xs)], 1)
    x = np.concatenate([bottom, top])
    edges = np.concatenate([np.stack([np.arange(n - 1), np.arange(1, n)], 1),
                            np.stack([np.arange(n, 2 * n - 1), np.arange(n + 1, 2 * n)], 1)])
    dx = np.zeros_like(x)
    dx[n:] = np.stack([rng.uniform(-0.3, 0.3, n), -2.0 * np.ones(n)], 1)  # 100× the gap
    dx[:n, 1] = rng.uniform(0, 0.2, n)

    def crossings(y):
        """Number of proper crossings between the two polylines (orientation tests)."""
        a, b = y[edges[: n - 1, 0]][:, None], y[edges[: n - 1, 1]][:, None]
        c, d = y[edges[n - 1:, 0]][None], y[edges[n - 1:, 1]][None]
        o1, o2 = _cross_np(b - a, c - a), _cross_np(b - a, d - a)
        o3, o4 = _cross_np(d - c, a - c), _cross_np(d - c, b - c)
        return int(np.sum((o1 * o2 <= 0) & (o3 * o4 <= 0)))

    # the uncapped step passes the strip through the other (the end state is below it again)
    path = np.linspace(0.0, 1.0, 4001)
    assert crossings(x) == 0 and max(crossings(x + t * dx) for t in path) > 0
    pairs, mask, n_found, overflow = sc.candidate_pairs(x, np.arange(2 * n), edges, 0.1, 512)
    assert n_found > 0 and not overflow
    alpha = float(max_step_pairs(*map(jnp.asarray, (x, dx, pairs, mask)), 0.9, 1.0))
    assert 0 < alpha < 1
    for t in np.linspace(0, alpha, 400):
        assert crossings(x + t * dx) == 0
    y = x + alpha * dx
    d = np_dist_sq(y[pairs[mask, 0]], y[pairs[mask, 1]], y[pairs[mask, 2]])
    assert d.min() > 0
    # masking: a slot holding a pair that would cap the step to ~1e-6 is ignored when masked
    xs = jnp.array([[0.5, 1e-6], [0.0, 0.0], [1.0, 0.0], [5.0, 5.0], [6.0, 5.0], [5.5, 6.0]])
    dxs = jnp.zeros((6, 2)).at[0, 1].set(-1.0)
    two = jnp.array([[3, 4, 5], [0, 1, 2]], dtype=jnp.int32)
    assert float(max_step_pairs(xs, dxs, two, jnp.array([True, False]), 0.9, 1.0)) == 1.0
    a_both = float(max_step_pairs(xs, dxs, two, jnp.array([True, True]), 0.9, 1.0))
    assert a_both == pytest.approx(0.9e-6, rel=1e-9)
    assert float(max_step_pairs(xs, dxs, two, jnp.array([False, False]), 0.9, 1.0)) == 1.0
    with pytest.raises(ValueError, match="safety"):
        sc.max_step_pairs(jnp.asarray(x), jnp.asarray(dx), jnp.asarray(pairs), jnp.asarray(mask), 1.0)


def test_pair_max_step_is_safe_on_random_motions():
    """α ≥ the provable Lipschitz bound, the distance at α is positive, no crossing on [0, α]."""
    rng = np.random.default_rng(10)
    n = 60
    z = rng.uniform(-1, 1, (n, 6))
    dz = 3.0 * rng.standard_normal((n, 6))
    dz[: n // 3] *= 1e3  # huge steps
    alpha = max_step_v(z, dz, 0.9, 1.0)
    t_imp = np.asarray(toi_v(z, dz))
    assert np.all(alpha <= 1.0) and np.all(alpha > 0)
    capped = 0
    for zi, dzi, ai, ti in zip(z, dz, alpha, t_imp):
        d0 = np.sqrt(np.sum((zi[0:2] - closest_point(zi[0:2], zi[2:4], zi[4:6])) ** 2))
        D = dzi.reshape(3, 2) - dzi.reshape(3, 2).mean(0)
        V = np.linalg.norm(D[0]) + max(np.linalg.norm(D[1]), np.linalg.norm(D[2]))
        assert ai >= min(1.0, 0.9 * d0 / V) * (1 - 1e-12)
        assert ai == pytest.approx(min(1.0, 0.9 * ti), rel=1e-12)
        ts = np.linspace(0, ai, 400)
        Z = zi[None] + ts[:, None] * dzi[None]
        d = np_dist_sq(Z[:, 0:2], Z[:, 2:4], Z[:, 4:6])
        assert d.min() > 0
        assert np.isinf(brute_force_toi(zi, dzi, ai, n_grid=2001))
        capped += ai < 1.0
    assert capped >= 5


def test_pair_max_step_lets_sliding_contact_move():
    """Tangential sliding at a tiny gap: no impact, so the step is not throttled to d0/V."""
    z = np.array([0.3, 1e-8, 0.0, 0.0, 1.0, 0.0])
    slide = np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert max_step_v(z, slide, 0.9, 1.0)[0] == 1.0
    assert max_step_v(z, slide, 0.9, np.inf)[0] == np.inf
    # for comparison the Lipschitz floor alone would allow only ~2e-8
    assert 0.9 * 1e-8 / (np.linalg.norm([1 / 3, 0]) + np.linalg.norm([1 / 6, 0])) < 3e-8
    # already in contact: no step at all
    on = np.array([0.3, 0.0, 0.0, 0.0, 1.0, 0.0])
    assert max_step_v(on, np.array([0.0, 1.0, 0, 0, 0, 0]), 0.9, 1.0)[0] == 0.0


def test_skin_max_step():
    skin_max_step = jax.jit(sc.skin_max_step)
    x_ref = jnp.array([[0.0, 0.0], [1.0, 0.0]])
    x = x_ref + jnp.array([[0.01, 0.0], [0.0, 0.0]])
    dx = jnp.array([[1.0, 0.0], [0.0, 0.0]])
    assert float(skin_max_step(x, dx, x_ref, 0.05)) == pytest.approx(0.04, rel=1e-12)
    assert float(skin_max_step(x, jnp.zeros_like(dx), x_ref, 0.05)) == np.inf
    # a node already beyond the skin (a candidate list built around another state): the
    # circle-exit time would be +inf moving away, or a re-entry time moving back (here 0.07),
    # i.e. no bound at all; the step bound is 0 instead
    far = x_ref + jnp.array([[0.06, 0.0], [0.0, 0.0]])
    from jaxgrow.contact import wall_max_step
    assert float(wall_max_step(far - x_ref, dx, 0.05)) == np.inf  # what an unguarded bound gives
    assert float(skin_max_step(far, dx, x_ref, 0.05)) == 0.0
    assert float(skin_max_step(far, -dx, x_ref, 0.05)) == 0.0


# --------------------------------------------------------------------- candidate pairs


def brute_force_pairs(x, nodes, edges, radius):
    out = []
    for p in nodes:
        for a, b in edges:
            if p in (a, b):
                continue
            c = closest_point(x[p], x[a], x[b])
            if np.sum((x[p] - c) ** 2) < radius**2:
                out.append((p, a, b))
    return np.array(out, dtype=np.int64).reshape(-1, 3)


def folded_loop(n, amp=0.08, waves=24, noise=0.0, rng=None):
    th = 2 * np.pi * np.arange(n) / n
    r = 0.5 + amp * np.sin(waves * th)
    if noise:
        r = r + noise * rng.uniform(-1, 1, n)
    x = np.stack([r * np.cos(th), r * np.sin(th)], 1)
    nodes = np.arange(n)
    return x, nodes, np.stack([nodes, np.roll(nodes, -1)], 1)


@pytest.mark.parametrize("radius_rel", [0.3, 1.5, 4.0])
def test_candidate_pairs_match_brute_force(radius_rel):
    rng = np.random.default_rng(11)
    x, nodes, edges = folded_loop(120, amp=0.15, waves=9, noise=0.01, rng=rng)
    # a second, squeezed loop inside, so pairs also link different loops
    x2 = 0.3 * x[:40] + 0.02
    x_all = np.concatenate([x, x2])
    nodes2 = 120 + np.arange(40)
    edges2 = np.stack([nodes2, np.roll(nodes2, -1)], 1)
    nodes_all, edges_all = np.concatenate([nodes, nodes2]), np.concatenate([edges, edges2])
    radius = radius_rel * np.linalg.norm(x[1] - x[0])
    pairs, mask, n_found, overflow = sc.candidate_pairs(x_all, nodes_all, edges_all, radius, 8000)
    ref = brute_force_pairs(x_all, nodes_all, edges_all, radius)
    assert n_found == len(ref) > 0 and not overflow
    assert pairs.dtype == np.int32 and pairs.shape == (8000, 3) and mask.sum() == n_found
    np.testing.assert_array_equal(pairs[mask], ref)  # same pairs, same order
    assert not np.any((pairs[mask, 0] == pairs[mask, 1]) | (pairs[mask, 0] == pairs[mask, 2]))
    np.testing.assert_array_equal(pairs[~mask], np.tile(pairs[0], ((~mask).sum(), 1)))


def test_candidate_pairs_overflow_and_filler():
    x, nodes, edges = folded_loop(80, amp=0.05, waves=6)
    radius = 2.5 * np.linalg.norm(x[1] - x[0])
    full = brute_force_pairs(x, nodes, edges, radius)
    pairs, mask, n_found, overflow = sc.candidate_pairs(x, nodes, edges, radius, 10)
    assert overflow and n_found == len(full) > 10 and mask.all()
    np.testing.assert_array_equal(pairs, full[:10])
    # nothing in range: all slots masked, each a node with an edge it is not part of
    pairs, mask, n_found, overflow = sc.candidate_pairs(x, nodes, edges, 1e-9, 4)
    assert n_found == 0 and not overflow and not mask.any()
    assert np.all((pairs[:, 0] != pairs[:, 1]) & (pairs[:, 0] != pairs[:, 2]))
    # padded slots are harmless: a masked energy sum has a finite gradient
    pairs, mask, _, _ = sc.candidate_pairs(x, nodes, edges, radius, len(full) + 7)

    def total(xx):
        e = jax.vmap(sc.pair_barrier, in_axes=(0, 0, 0, None, None))(
            xx[pairs[:, 0]], xx[pairs[:, 1]], xx[pairs[:, 2]], radius, 1.0)
        return jnp.sum(jnp.where(mask, e, 0.0))

    g = jax.jit(jax.grad(total))(jnp.asarray(x))
    assert np.all(np.isfinite(np.asarray(g))) and np.abs(np.asarray(g)).max() > 0
    for bad in (dict(radius=0.0), dict(capacity=0), dict(capacity=2.5)):
        kw = dict(radius=radius, capacity=10) | bad
        with pytest.raises(ValueError, match=next(iter(bad))):
            sc.candidate_pairs(x, nodes, edges, **kw)
    with pytest.raises(ValueError, match="boundary_edges"):
        sc.candidate_pairs(x, nodes, edges + 1000, radius, 10)


def test_candidate_pairs_on_the_annulus_mesh_and_speed():
    from jaxgrow.mesh import annulus_mesh

    mesh = annulus_mesh(0.5, n_theta=64, n_r=2)
    nodes = np.concatenate([mesh.inner_nodes, mesh.outer_nodes])
    edges = np.concatenate([mesh.inner_edges, mesh.outer_edges])
    X, ie = mesh.nodes, mesh.inner_edges
    ell = np.linalg.norm(X[ie[:, 1]] - X[ie[:, 0]], axis=1).min()
    # undeformed: a smooth loop has no pair closer than (nearly) an edge length
    _, _, n_found, _ = sc.candidate_pairs(mesh.nodes, nodes, edges, 0.5 * ell, 16)
    assert n_found == 0
    # ~600 boundary nodes of a folded loop: fast enough to rebuild every Newton iteration
    x, nodes, edges = folded_loop(600)
    radius = 2.0 * np.linalg.norm(x[1] - x[0])
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        pairs, mask, n_found, overflow = sc.candidate_pairs(x, nodes, edges, radius, 8192)
        times.append(time.perf_counter() - t0)
    assert n_found > 600 and not overflow
    assert min(times) < 0.02, f"candidate_pairs took {min(times) * 1e3:.1f} ms for 600 nodes"
