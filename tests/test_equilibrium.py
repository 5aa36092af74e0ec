"""Implicit-function gradients of the equilibrium against central finite differences of the full
Newton solve (float64), under jit and vmap; differentiable geometry against make_params."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgrow as jg
from jaxgrow import growth_fields as gf
from jaxgrow.equilibrium import make_equilibrium, tube_params
from jaxgrow.inverse import polygon_area, signed_distances

# The Inverse stage is work in progress (see the issue): its tests run in the slow tier.
pytestmark = pytest.mark.slow

H_FD = 1e-5
RTOL = 1e-5


@pytest.fixture(scope="module")
def tube():
    assert jnp.zeros(()).dtype == jnp.float64
    return jg.ConfinedTube(jg.annulus_mesh(0.6, 48, 6))


def observables(tube, params, y, points):
    """(inner radius, lumen area, contour misfit) of a state."""
    c = (params.X + y.reshape(-1, 2))[tube.inner_nodes]
    return jnp.stack([jnp.mean(jnp.linalg.norm(c, axis=1)), polygon_area(c),
                      0.5 * jnp.mean(signed_distances(points, c) ** 2)])


def make_points():
    th = np.linspace(0, 2 * np.pi, 37)[:-1] + 0.01
    r = 0.47 + 0.004 * np.cos(3 * th)
    return jnp.asarray(np.stack([r * np.cos(th), r * np.sin(th)], 1))


def fd_check(f, s0):
    """f: scalar → (3,) observables. Compare jit(jacrev) and jacfwd with central FD."""
    fd = (f(s0 + H_FD) - f(s0 - H_FD)) / (2 * H_FD)
    rev = jax.jit(jax.jacrev(f))(s0)
    fwd = jax.jacfwd(f)(s0)
    np.testing.assert_allclose(rev, fd, rtol=RTOL, atol=1e-9)
    np.testing.assert_allclose(fwd, rev, rtol=1e-10, atol=1e-12)
    assert np.all(np.abs(fd) > 1e-4)  # a real sensitivity was tested


def test_tube_params_match_make_params(tube):
    for ab, gap in ((0.6, 0.0), (0.55, 0.2)):
        mesh = jg.annulus_mesh(ab, 48, 6)
        ref = tube.make_params(mesh, gap=gap)
        got = tube_params(tube, ab=ab, gap=gap)
        for a, b in zip(jax.tree.leaves(ref), jax.tree.leaves(got)):
            np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-12, atol=1e-13)


def test_uniform_g_gradient_matches_fd_and_closed_form(tube):
    eq = make_equilibrium(tube)
    p, pts = tube.params, make_points()
    y0 = tube.initial_displacement(p)
    f = lambda s: observables(tube, p, eq(p, tube.growth(s), y0).y, pts)  # noqa: E731
    fd_check(f, 1.1)
    # closed form: a = sqrt(1 − g²(1 − A²)), da/dg = −g(1 − A²)/a (incompressible)
    a = np.sqrt(1 - 1.21 * 0.64)
    assert abs(float(jax.grad(lambda s: f(s)[0])(1.1)) / (-1.1 * 0.64 / a) - 1) < 5e-3


@pytest.mark.parametrize("which", ["g_r", pytest.param("g_theta", marks=pytest.mark.slow)])
def test_anisotropic_gradient(tube, which):
    eq = make_equilibrium(tube)
    p, pts = tube.params, make_points()
    y0 = tube.initial_displacement(p)

    def f(s):
        g = tube.growth(s, 1.1) if which == "g_r" else tube.growth(1.1, s)
        return observables(tube, p, eq(p, g, y0).y, pts)

    fd_check(f, 1.08)


def test_radial_field_gradient(tube):
    eq, field = make_equilibrium(tube), gf.radial(2)
    p, pts = tube.params, make_points()
    y0 = tube.initial_displacement(p)
    f = lambda c1: observables(  # noqa: E731
        tube, p, eq(p, field.growth(jnp.stack([jnp.log(1.1), c1]), p, tube.mesh), y0).y, pts)
    fd_check(f, 0.02)


@pytest.mark.slow
def test_fourier_field_gradient():
    # the default material (κ/μ = 3e4): the equilibrium solve takes projected-Newton steps
    # while the non-uniform growth is far from balanced (EQUILIBRIUM_PSD_RTOL)
    tube = jg.ConfinedTube(jg.annulus_mesh(0.6, 48, 6))
    eq, field = make_equilibrium(tube), gf.fourier(2)
    p, pts = tube.params, make_points()
    y_u = eq(p, field.growth(jnp.array([np.log(1.1), 0, 0, 0, 0.0]), p, tube.mesh),
             tube.initial_displacement(p)).y
    f = lambda a2: observables(  # noqa: E731
        tube, p, eq(p, field.growth(jnp.array([np.log(1.1), 0.0, 0.0, 1.0, 0.0]) * 0
                                    + jnp.stack([jnp.log(1.1), 0.0, 0.0, a2, 0.0]), p, tube.mesh),
                    y_u).y, pts)
    fd = (f(0.004 + H_FD) - f(0.004 - H_FD)) / (2 * H_FD)
    rev = jax.jit(jax.jacrev(f))(0.004)
    np.testing.assert_allclose(rev, fd, rtol=RTOL, atol=1e-9)
    assert abs(fd[2]) > 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("name", ["kappa", "ab", "gap"])
def test_material_and_geometry_gradients(tube, name):
    eq, pts = make_equilibrium(tube), make_points()
    s0 = {"kappa": 3e4, "ab": 0.6, "gap": 0.1}[name]

    def f(s):
        kw = {"gap": 0.1} if name != "gap" else {}
        kw[name] = s
        p = tube_params(tube, **kw)
        return observables(tube, p, eq(p, tube.growth(1.1), tube.initial_displacement(p)).y, pts)

    if name == "kappa":  # relative step for a large parameter
        # weak sensitivity (∝ 1/κ): Richardson-extrapolated central FD with relative steps 2e-2, 1e-2
        g = lambda t: f(s0 * (1 + t))  # noqa: E731
        d = lambda h: (g(h) - g(-h)) / (2 * h)  # noqa: E731
        fd = (4 * d(1e-2) - d(2e-2)) / 3
        rev = jax.jit(jax.jacrev(g))(0.0)
        np.testing.assert_allclose(rev, fd, rtol=RTOL, atol=1e-12)
        assert np.all(np.abs(fd) > 1e-8)
        batch, f_v = jnp.array([0.0, 0.5]), g  # vmap: κ/μ = 3e4 and 4.5e4
    else:
        fd_check(f, s0)
        batch, f_v = jnp.array([s0, 1.2 * s0]), f
    # under vmap: a batch of two parameter values against FD at each
    batched = jax.jit(jax.vmap(jax.jacrev(f_v)))(batch)
    for k, s in enumerate(np.asarray(batch)):
        if name == "kappa":
            g_s = lambda t, s=s: g(s + (1 + s) * t)  # noqa: E731  relative steps about κ(s)
            d_s = lambda h: (g_s(h) - g_s(-h)) / (2 * h)  # noqa: E731
            fd = (4 * d_s(1e-2) - d_s(2e-2)) / 3 / (1 + s)
            np.testing.assert_allclose(batched[k], fd, rtol=RTOL, atol=1e-12)
        else:
            fd = (f(s + H_FD) - f(s - H_FD)) / (2 * H_FD)
            np.testing.assert_allclose(batched[k], fd, rtol=RTOL, atol=1e-9)


def test_vmap_of_gradient_equals_loop_and_fd(tube):
    eq = make_equilibrium(tube)
    p, pts = tube.params, make_points()
    y0 = tube.initial_displacement(p)
    f = lambda s: observables(tube, p, eq(p, tube.growth(s), y0).y, pts)  # noqa: E731
    gs = jnp.array([1.06, 1.1])
    batched = jax.jit(jax.vmap(jax.jacrev(f)))(gs)
    for k, g in enumerate(np.asarray(gs)):
        fd = (f(g + H_FD) - f(g - H_FD)) / (2 * H_FD)
        np.testing.assert_allclose(batched[k], fd, rtol=RTOL, atol=1e-9)


# one field under vmap, the one with most parameters (the radial and anisotropic fields'
# gradients have tests of their own: test_radial_field_gradient, test_anisotropic_gradient)
@pytest.mark.parametrize("spec,thetas", [
    ("fourier:2", [[np.log(1.1), 0.008, -0.006, 0.005, 0.004],
                   [np.log(1.08), -0.004, 0.01, 0.0, -0.006]]),
])
def test_every_field_parameter_gradient_under_vmap(tube, spec, thetas):
    # the Jacobian of (inner radius, lumen area, contour misfit) with respect to every parameter
    # of the field, for a batch of two parameter vectors under jit(vmap(jacrev)), against central
    # FD of the full solve, one parameter at a time (the default material, κ/μ = 3e4)
    field = gf.parse_field(spec)
    eq, p, pts = make_equilibrium(tube), tube.params, make_points()
    batch = jnp.asarray(thetas)
    # warm start: the uniform state at the first vector's mean growth
    y_u = eq(p, tube.growth(float(np.exp(batch[0, 0]))), tube.initial_displacement(p)).y
    f = lambda th: observables(tube, p, eq(p, field.growth(th, p, tube.mesh), y_u).y, pts)  # noqa: E731
    jac = np.asarray(jax.jit(jax.vmap(jax.jacrev(f)))(batch))  # (2, 3, n_params)
    assert jac.shape == (2, 3, field.n_params)
    for b in range(2):
        for i in range(field.n_params):
            e = jnp.zeros(field.n_params).at[i].set(H_FD)
            fd = np.asarray(f(batch[b] + e) - f(batch[b] - e)) / (2 * H_FD)
            # 1e-6, tighter than the acceptance's 1e-5: the tangent solve once used the Newton
            # steps' shifted Hessian and was off by 4e-5 here (measured agreement now ~1e-9)
            np.testing.assert_allclose(jac[b, :, i], fd, rtol=1e-6, atol=1e-10,
                                       err_msg=f"{spec} parameter {field.names[i]}, batch {b}")
            assert np.abs(fd).max() > 1e-5  # a real sensitivity was tested


def test_failed_solve_is_flagged(tube):
    from jaxgrow.equilibrium import check_converged
    from jaxgrow.model import SolveFailed

    tube2 = jg.ConfinedTube(jg.annulus_mesh(0.6, 48, 6), options=jg.NewtonOptions(max_iterations=2))
    eq = make_equilibrium(tube2)
    res = eq(tube2.params, tube2.growth(1.1), tube2.initial_displacement())
    assert int(res.status) != 0
    with pytest.raises(SolveFailed, match="max_iterations"):
        check_converged(res)


def test_non_uniform_growth_solve_projected_phase_reaches_the_exact_newton_equilibrium():
    # A Fourier growth field (amplitudes 0.02) switched on at the uniform g = 1.1 state, default
    # κ/μ: the equilibrium solve (projected Newton above EQUILIBRIUM_PSD_RTOL, then exact)
    # converges in a few tens of iterations, and to the same state as exact Newton with the
    # PSD model only as a fallback (a second method; it needs many more iterations)
    from jaxgrow.equilibrium import EQUILIBRIUM_PSD_RTOL, pinned_problem
    from jaxgrow.solvers.newton import newton_solve

    tube = jg.ConfinedTube(jg.annulus_mesh(0.6, 48, 6))
    p = tube.params
    problem, _, _ = pinned_problem(tube)
    f = gf.fourier(3)
    eq = jax.jit(make_equilibrium(tube, gauge=False))
    y_u = eq(p, f.growth(f.from_natural([1.1] + [0.0] * 6), p, tube.mesh),
             tube.initial_displacement(p)).y
    g = f.growth(f.from_natural([1.1, 0.02, -0.015, 0.01, 0.02, -0.02, 0.01]), p, tube.mesh)
    hybrid = eq(p, g, y_u)
    assert int(hybrid.status) == 0 and int(hybrid.iterations) <= 40
    opts = tube.options._replace(max_iterations=3000, psd_rtol=float("inf"))
    exact = jax.jit(lambda y: newton_solve(problem, y, (p, g), opts))(y_u)
    assert int(exact.status) == 0 and int(exact.iteration) > 3 * int(hybrid.iterations)
    np.testing.assert_allclose(np.asarray(hybrid.y), np.asarray(exact.y), atol=1e-8)
    assert EQUILIBRIUM_PSD_RTOL > tube.options.rtol


def test_gradients_are_the_same_with_every_linear_solver():
    """The implicit-function gradient (reverse and forward mode) of the observables with
    respect to g, through equilibria solved and differentiated with KLU, PARDISO and the dense
    backend: the same to round-off (the backends are independent factorizations)."""
    import platform
    import sys

    names = ["klu", "dense"] + (["pardiso"] if platform.machine() == "x86_64"
                                and sys.platform == "linux" else [])
    pts = make_points()
    grads = {}
    for name in names:
        t = jg.ConfinedTube(jg.annulus_mesh(0.6, 48, 6), linear_solver=name)
        eq = make_equilibrium(t)
        p = t.params
        y0 = t.initial_displacement(p)
        f = lambda s, t=t, eq=eq, p=p, y0=y0: observables(t, p, eq(p, t.growth(s), y0).y, pts)  # noqa: E731
        grads[name] = (np.asarray(jax.jacrev(f)(1.1)), np.asarray(jax.jacfwd(f)(1.1)))
    ref = grads["klu"][0]
    assert np.all(np.abs(ref) > 1e-4)
    for name, (rev, fwd) in grads.items():
        np.testing.assert_allclose(rev, ref, rtol=1e-8, err_msg=name)
        np.testing.assert_allclose(fwd, ref, rtol=1e-8, err_msg=name)
