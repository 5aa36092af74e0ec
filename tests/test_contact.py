"""IPC wall barrier and exact feasibility step bounds (jaxgrow.contact)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrow import contact
from jaxgrow.contact import ipc_barrier, wall_barrier_parameters

# jitted once: eager dispatch compiles every primitive per shape, which is slow on the CPU
wall_distance = jax.jit(contact.wall_distance)
wall_energy = jax.jit(contact.wall_energy)
wall_max_step = jax.jit(contact.wall_max_step)
inversion_max_step = jax.jit(contact.inversion_max_step)
barrier = jax.jit(ipc_barrier)

DHAT = 0.01


def barrier_closed_form(d, dhat):
    return -((d - dhat) ** 2) * np.log(d / dhat)


def barrier_derivative(d, dhat):
    return -2 * (d - dhat) * np.log(d / dhat) - (d - dhat) ** 2 / d


def test_barrier_values():
    d = np.geomspace(1e-8, 0.999 * DHAT, 40)
    np.testing.assert_allclose(barrier(jnp.asarray(d), DHAT), barrier_closed_form(d, DHAT), rtol=1e-12)
    assert np.all(np.asarray(barrier(jnp.asarray(d), DHAT)) > 0)
    beyond = jnp.array([DHAT, 1.0001 * DHAT, 0.5, 10.0])
    np.testing.assert_array_equal(barrier(beyond, DHAT), 0.0)
    assert np.all(np.isposinf(np.asarray(barrier(jnp.array([0.0, -1e-12, -3.0]), DHAT))))
    # decreasing in d, unbounded as d → 0
    vals = np.asarray(barrier(jnp.asarray(d), DHAT))
    assert np.all(np.diff(vals) < 0)
    assert float(ipc_barrier(jnp.asarray(1e-300), DHAT)) > 1e-4 * 600


def test_barrier_gradient_and_smoothness_at_dhat():
    grad = jax.jit(jax.vmap(jax.grad(ipc_barrier), in_axes=(0, None)))
    hess = jax.jit(jax.vmap(jax.grad(jax.grad(ipc_barrier)), in_axes=(0, None)))
    d = np.geomspace(1e-6, 0.999 * DHAT, 30)
    np.testing.assert_allclose(grad(jnp.asarray(d), DHAT), barrier_derivative(d, DHAT), rtol=1e-11)
    # C¹ (in fact C²) at d̂: value, first and second derivative → 0 from below
    for eps in (1e-3, 1e-5):
        dm = jnp.asarray(DHAT * (1 - eps))
        assert float(ipc_barrier(dm, DHAT)) < 2 * (DHAT * eps) ** 2 * eps
        assert abs(float(jax.grad(ipc_barrier)(dm, DHAT))) < 4 * DHAT * eps**2
        assert abs(float(jax.grad(jax.grad(ipc_barrier))(dm, DHAT))) < 10 * eps
    # the derivative of the closed form by central differences near d̂ agrees with autodiff
    dd = 0.9 * DHAT
    h = 1e-8
    fd = (barrier_closed_form(dd + h, DHAT) - barrier_closed_form(dd - h, DHAT)) / (2 * h)
    assert float(jax.grad(ipc_barrier)(jnp.asarray(dd), DHAT)) == pytest.approx(fd, rel=1e-6)
    # finite everywhere, zero where the barrier is inactive or infinite
    everywhere = jnp.array([-1.0, 0.0, 1e-12, 0.5 * DHAT, DHAT, 2 * DHAT, 5.0])
    g = np.asarray(grad(everywhere, DHAT))
    H = np.asarray(hess(everywhere, DHAT))
    assert np.all(np.isfinite(g)) and np.all(np.isfinite(H))
    np.testing.assert_array_equal(g[[0, 1, 4, 5, 6]], 0.0)
    assert g[2] < 0 and g[3] < 0 and H[3] > 0


def test_wall_energy_and_parameters():
    rng = np.random.default_rng(0)
    rc = 1.0
    theta = rng.uniform(0, 2 * np.pi, 12)
    r = rc - rng.uniform(0, 2 * DHAT, 12)
    x = np.stack([r * np.cos(theta), r * np.sin(theta)], -1)
    w = rng.uniform(0.5, 1.5, 12)
    d = wall_distance(jnp.asarray(x), rc)
    np.testing.assert_allclose(d, rc - r, rtol=1e-12, atol=1e-16)
    active = (rc - r) < DHAT
    expected = 3.0 * np.sum(w[active] * barrier_closed_form((rc - r)[active], DHAT))
    assert float(wall_energy(jnp.asarray(x), jnp.asarray(w), rc, DHAT, 3.0)) == pytest.approx(expected, rel=1e-12)
    # rotation about the wall centre leaves the wall energy unchanged
    c, s = np.cos(0.7), np.sin(0.7)
    xq = x @ np.array([[c, -s], [s, c]]).T
    assert float(wall_energy(jnp.asarray(xq), jnp.asarray(w), rc, DHAT, 3.0)) == pytest.approx(expected, rel=1e-12)
    dhat, kb = wall_barrier_parameters(2.0, 0.05, dhat_rel=1e-3, stiffness_rel=0.1)
    assert dhat == pytest.approx(5e-5, rel=1e-15) and kb == pytest.approx(0.1 * 2.0 / 5e-5, rel=1e-15)


def bisect_first_time(is_ok, t_hi, n_grid=4001, iters=200):
    """Brute force: first t in (0, t_hi] at which is_ok(t) is False, by a grid then bisection."""
    ts = np.linspace(0, t_hi, n_grid)
    oks = np.array([is_ok(t) for t in ts])
    if oks.all():
        return np.inf
    k = int(np.argmin(oks))
    lo, hi = ts[k - 1], ts[k]
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        if is_ok(mid):
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-15 * hi:
            break
    return 0.5 * (lo + hi)


def test_wall_max_step_exact_crossing():
    rng = np.random.default_rng(1)
    rc = 1.0
    for _ in range(6):
        n = 7
        theta = rng.uniform(0, 2 * np.pi, n)
        r = rng.uniform(0.5, 0.99, n)
        x = np.stack([r * np.cos(theta), r * np.sin(theta)], -1)
        dx = 0.5 * rng.standard_normal((n, 2))
        alpha = float(wall_max_step(jnp.asarray(x), jnp.asarray(dx), rc))
        # per node the exit time of the ray from the disc; the bound is the minimum
        per_node = [bisect_first_time(lambda t, i=i: np.linalg.norm(x[i] + t * dx[i]) < rc, 20.0) for i in range(n)]
        assert alpha == pytest.approx(min(per_node), rel=1e-10)
        assert np.linalg.norm(x + alpha * dx, axis=1).max() == pytest.approx(rc, rel=1e-12)


def test_wall_max_step_special_cases():
    x = jnp.array([[0.5, 0.0], [0.0, -0.3]])
    # at rest: never crosses
    assert float(wall_max_step(x, jnp.zeros_like(x), 1.0)) == np.inf
    # radial motion: exact times (1 − 0.5)/1 outward and (1 + 0.5)/1 inward
    one = jnp.array([[0.5, 0.0]])
    assert float(wall_max_step(one, jnp.array([[1.0, 0.0]]), 1.0)) == pytest.approx(0.5, rel=1e-14)
    assert float(wall_max_step(one, jnp.array([[-1.0, 0.0]]), 1.0)) == pytest.approx(1.5, rel=1e-14)
    # tangential motion from (0.5, 0): |x + t dx|² = 0.25 + t² = 1 → t = √0.75
    assert float(wall_max_step(one, jnp.array([[0.0, 2.0]]), 1.0)) == pytest.approx(np.sqrt(0.75) / 2, rel=1e-14)
    # one node at rest, one moving: only the moving one bounds the step
    assert float(wall_max_step(x, jnp.array([[0.0, 0.0], [0.0, -1.0]]), 1.0)) == pytest.approx(0.7, rel=1e-14)


@pytest.mark.parametrize("scale", [1.0, 1e-3, 1e-6, 1e-9])
@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_wall_max_step_scales_inversely_with_step(scale, direction):
    """Invariance: α(x, s·dx) = α(x, dx)/s (the crossing point is the same)."""
    x = jnp.array([[0.5, 0.0], [0.2, 0.6]])
    dx = direction * jnp.array([[1.0, 0.3], [0.4, -0.2]])
    a1 = float(wall_max_step(x, dx, 1.0))
    a_s = float(wall_max_step(x, scale * dx, 1.0))
    assert a_s * scale == pytest.approx(a1, rel=1e-9)


def signed_areas(x, tris):
    p = x[tris]
    d1, d2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    return d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]


def test_inversion_max_step_exact_first_zero():
    rng = np.random.default_rng(2)
    tris = np.array([[0, 1, 2], [1, 3, 2], [2, 3, 4]])
    X = np.array([[0.0, 0.0], [1.0, 0.0], [0.2, 1.0], [1.1, 0.9], [0.7, 1.8]])
    assert np.all(signed_areas(X, tris) > 0)
    hits = 0
    for _ in range(10):
        dx = rng.standard_normal(X.shape)
        alpha = float(inversion_max_step(jnp.asarray(X), jnp.asarray(dx), jnp.asarray(tris)))
        ref = bisect_first_time(lambda t: np.all(signed_areas(X + t * dx, tris) > 0), 20.0)
        if np.isinf(ref):
            assert alpha == np.inf or alpha > 20.0
        else:
            hits += 1
            assert alpha == pytest.approx(ref, rel=1e-9)
            assert np.min(np.abs(signed_areas(X + alpha * dx, tris))) < 1e-12
    assert hits >= 5


def test_inversion_max_step_linear_case():
    """Only one vertex moves: det(dDs) = 0, the signed area is linear in t."""
    X = jnp.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    tris = jnp.array([[0, 1, 2]])
    # vertex 2 moves straight down at speed 2: area ∝ 1 − 2t → t = 0.5
    dx = jnp.array([[0.0, 0.0], [0.0, 0.0], [0.3, -2.0]])
    assert float(inversion_max_step(X, dx, tris)) == pytest.approx(0.5, rel=1e-14)
    # vertex 2 moves away from the opposite edge: no positive root
    assert float(inversion_max_step(X, -dx, tris)) == np.inf
    # vertex 2 slides parallel to the opposite edge: area constant, no root
    assert float(inversion_max_step(X, jnp.array([[0.0, 0.0], [0.0, 0.0], [5.0, 0.0]]), tris)) == np.inf


def test_inversion_max_step_no_root_cases():
    X = jnp.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    tris = jnp.array([[0, 1, 2]])
    # uniform expansion and rigid translation never invert
    assert float(inversion_max_step(X, X, tris)) == np.inf
    assert float(inversion_max_step(X, jnp.ones_like(X) * jnp.array([0.3, -0.7]), tris)) == np.inf
    # uniform contraction x + t(−X): area ∝ (1 − t)² → first zero at t = 1
    assert float(inversion_max_step(X, -X, tris)) == pytest.approx(1.0, rel=1e-7)
    # reflection path x + t·dx with x ↦ (x, −y) at t = 1: area ∝ (1 − 2t) → t = 1/2 (a = 0 too)
    dx = jnp.stack([jnp.zeros(3), -2 * X[:, 1]], -1)
    assert float(inversion_max_step(X, dx, tris)) == pytest.approx(0.5, rel=1e-14)
    # path towards a rotation R(φ): Ds(t) = (I + t(R − I)) Ds, det(I + t(R − I)) =
    # (1 − t(1 − cos φ))² + t² sin² φ > 0 for sin φ ≠ 0: never inverts
    for phi in (0.3, 2.0):
        c, s = np.cos(phi), np.sin(phi)
        dx = X @ (jnp.array([[c, -s], [s, c]]) - jnp.eye(2)).T
        assert float(inversion_max_step(X, dx, tris)) == np.inf
    # ... but for φ = π the factor is (1 − 2t)²: a double root at t = 1/2
    assert float(inversion_max_step(X, -2.0 * X, tris)) == pytest.approx(0.5, rel=1e-7)


@pytest.mark.parametrize("scale", [1e-4, 1e-8])
def test_inversion_max_step_scales_inversely_with_step(scale):
    X = jnp.array([[0.0, 0.0], [1.0, 0.0], [0.2, 1.0]])
    tris = jnp.array([[0, 1, 2]])
    dx = jnp.array([[0.1, 0.2], [-0.4, 0.3], [0.5, -1.2]])
    a1 = float(inversion_max_step(X, dx, tris))
    assert np.isfinite(a1)
    assert float(inversion_max_step(X, scale * dx, tris)) * scale == pytest.approx(a1, rel=1e-8)


# --- polar line-search path for nodes on the wall ------------------------------------------

polar_step = jax.jit(contact.polar_step)
wall_max_step_polar = jax.jit(contact.wall_max_step_polar)


def test_polar_step_tangent_and_radius():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(7, 2))
    dx = 0.5 * rng.normal(size=(7, 2))
    h = 1e-6  # tangent at α = 0 is dx (central difference, error O(h²))
    fd = (np.asarray(polar_step(x, dx, h)) - np.asarray(polar_step(x, dx, -h))) / (2 * h)
    np.testing.assert_allclose(fd, dx, rtol=1e-8, atol=1e-8)
    # radius changes exactly by α·dr, angle by α·dθ/r
    a = 0.37
    r = np.linalg.norm(x, axis=1)
    assert np.all(r + a * np.sum(dx * x, 1) / r > 0)  # the path stays away from the origin
    dr = np.sum(dx * x, 1) / r
    dt = (x[:, 0] * dx[:, 1] - x[:, 1] * dx[:, 0]) / r
    xn = np.asarray(polar_step(x, dx, a))
    np.testing.assert_allclose(np.linalg.norm(xn, axis=1), r + a * dr, rtol=1e-13)
    ang = np.unwrap(np.arctan2(xn[:, 1], xn[:, 0]) - np.arctan2(x[:, 1], x[:, 0]))
    np.testing.assert_allclose(np.mod(ang + np.pi, 2 * np.pi) - np.pi, a * dt / r, atol=1e-13)


def test_sliding_node_is_pinned_by_straight_steps_but_not_by_polar_ones():
    # a node d = 1e-12 inside a wall of radius 1 moving tangentially at unit speed: a straight
    # step leaves the circle at α = sqrt(2Rd + d²)… ≈ 1.4e-6 (the chord), the polar path never
    Rc, d = 1.0, 1e-12
    x = jnp.array([[Rc - d, 0.0]])
    dx = jnp.array([[0.0, 1.0]])
    a_lin = float(wall_max_step(x, dx, Rc))
    np.testing.assert_allclose(a_lin, np.sqrt(Rc**2 - (Rc - d) ** 2), rtol=1e-3)
    assert float(wall_max_step_polar(x, dx, Rc)) == np.inf
    # moving outward at speed v: exact polar bound d / v
    dx = jnp.array([[2.0, 5.0]])
    np.testing.assert_allclose(float(wall_max_step_polar(x, dx, Rc)), d / 2.0, rtol=1e-3)
    xn = np.asarray(polar_step(x, dx, 0.999 * d / 2.0))
    assert np.linalg.norm(xn) < Rc
