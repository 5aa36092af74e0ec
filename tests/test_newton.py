"""Generic damped Newton (jaxgrow.solvers.newton) on problems with known minimisers, and the
sparse linear solves (jaxgrow.solvers.linear) against SciPy and dense JAX."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from jaxgrow.solvers.backends import sparse_solve
from jaxgrow.solvers.linear import SparseMatrix, require_float64, sparse_matvec
from jaxgrow.solvers.newton import (
    NewtonOptions,
    NewtonProblem,
    NewtonStatus,
    newton_init,
    newton_solve,
    newton_step,
    status_message,
)


def make_problem(f, max_step=None, value_and_grad=None, hessian=None):
    return NewtonProblem(
        value=f,
        value_and_grad=value_and_grad or jax.value_and_grad(f),
        hessian=hessian or jax.hessian(f),
        linear_solve=jnp.linalg.solve,
        residual_scale=lambda args: 1.0,
        max_step=max_step,
    )


# options travel as a pytree of traced scalars, so changing them does not recompile
_solve_jit = jax.jit(newton_solve, static_argnums=0)
_step_jit = jax.jit(newton_step, static_argnums=0)


def solve(problem, y0, args, options=NewtonOptions()):
    return _solve_jit(problem, jnp.asarray(y0, dtype=float), args, options)


# --- strictly convex quadratic: one exact Newton step ----------------------------------------

def quadratic(y, args):
    A, b = args
    return 0.5 * y @ A @ y - b @ y


QUAD = make_problem(quadratic)


def test_quadratic_one_iteration_exact():
    rng = np.random.default_rng(0)
    M = rng.standard_normal((5, 5))
    A = jnp.asarray(M @ M.T + 5 * np.eye(5))
    b = jnp.asarray(rng.standard_normal(5))
    st = solve(QUAD, np.full(5, 3.0), (A, b))
    assert int(st.status) == NewtonStatus.CONVERGED
    assert int(st.iteration) == 1
    assert float(st.last_alpha) == 1.0
    assert int(st.n_backtracks) == 0 and int(st.n_fallback) == 0
    y_exact = np.linalg.solve(np.asarray(A), np.asarray(b))
    np.testing.assert_allclose(st.y, y_exact, rtol=1e-12)
    # the minimum value −½ bᵀA⁻¹b
    assert float(st.f) == pytest.approx(-0.5 * float(b @ y_exact), rel=1e-12)
    assert float(st.residual) == pytest.approx(float(jnp.linalg.norm(A @ st.y - b)), abs=1e-14)


def test_converged_start_takes_no_iteration():
    A, b = 2.0 * jnp.eye(5), jnp.arange(1.0, 6.0)
    st = solve(QUAD, b / 2, (A, b))  # starts at the minimiser A⁻¹b
    assert int(st.status) == NewtonStatus.CONVERGED and int(st.iteration) == 0
    np.testing.assert_array_equal(st.y, b / 2)
    assert float(st.residual) == 0.0


# --- Rosenbrock ------------------------------------------------------------------------------

def rosenbrock(y, args):
    a, b = args
    return (a - y[0]) ** 2 + b * (y[1] - y[0] ** 2) ** 2


ROSEN = make_problem(rosenbrock)


@pytest.mark.parametrize("a, y0", [(1.0, (-1.2, 1.0)), (1.0, (2.0, -1.0)), (-0.5, (1.5, 2.0))])
def test_rosenbrock_converges_to_known_minimiser(a, y0):
    st = solve(ROSEN, y0, (a, 100.0))
    assert int(st.status) == NewtonStatus.CONVERGED, status_message(st.status)
    np.testing.assert_allclose(st.y, [a, a * a], rtol=1e-8, atol=1e-10)
    assert float(st.f) < 1e-16
    assert 1 < int(st.iteration) < 50
    # Armijo backtracking was needed from the classic start
    if y0 == (-1.2, 1.0):
        assert int(st.n_backtracks) > 0


def test_max_iterations_status():
    st = solve(ROSEN, (-1.2, 1.0), (1.0, 100.0), NewtonOptions(max_iterations=1))
    assert int(st.status) == NewtonStatus.MAX_ITERATIONS
    assert int(st.iteration) == 1
    # the one step taken still decreased f (Armijo)
    assert float(st.f) < float(rosenbrock(jnp.array([-1.2, 1.0]), (1.0, 100.0)))


def test_manual_stepping_matches_driver():
    opts = NewtonOptions()
    args = (1.0, 100.0)
    st = newton_init(ROSEN, jnp.array([-1.2, 1.0]), args, opts)
    step = jax.jit(lambda s: newton_step(ROSEN, s, args, opts))
    fs = [float(st.f)]
    while int(st.status) == NewtonStatus.RUNNING:
        st = step(st)
        fs.append(float(st.f))
    ref = solve(ROSEN, (-1.2, 1.0), args, opts)
    assert int(st.iteration) == int(ref.iteration) and int(st.status) == int(ref.status)
    np.testing.assert_allclose(st.y, ref.y, rtol=1e-14)
    assert np.all(np.diff(fs) <= 0)  # monotone decrease


# --- non-convex: fallback to steepest descent -------------------------------------------------

def double_well(y, args):
    return jnp.sum(y**4 - y**2)


def test_negative_curvature_uses_gradient_fallback():
    """Hessian −2 + 12y² < 0 at y = 0.1: the Newton direction ascends, so −∇f is used.
    Minimiser of y⁴ − y² for y > 0 is 1/√2."""
    st = solve(make_problem(double_well), [0.1], None)
    assert int(st.status) == NewtonStatus.CONVERGED
    assert int(st.n_fallback) >= 1
    np.testing.assert_allclose(st.y, [1 / np.sqrt(2)], rtol=1e-10)


# --- 1-D log barrier with a feasibility step bound --------------------------------------------

def barrier_value(y, c, outside):
    inside = y[0] > 0
    return jnp.where(inside, c * y[0] - jnp.log(jnp.where(inside, y[0], 1.0)), outside)


def barrier_max_step(y, p, c):
    return jnp.where(p[0] < 0, -y[0] / p[0], jnp.inf)


def barrier_inf(y, c):
    return barrier_value(y, c, jnp.inf)


def barrier_poisoned(y, c):
    return barrier_value(y, c, -1e10)


BARRIER = make_problem(barrier_inf, max_step=barrier_max_step)
POISONED = make_problem(barrier_poisoned, max_step=barrier_max_step)
POISONED_UNCAPPED = make_problem(barrier_poisoned)
TIGHT = NewtonOptions(rtol=1e-12)


@pytest.mark.parametrize("c, y0", [(1.0, 3.0), (4.0, 2.0), (0.5, 9.0)])
def test_log_barrier_with_max_step(c, y0):
    """f = c y − ln y (+inf for y ≤ 0), minimiser 1/c. From y0 > 2/c the undamped Newton step
    y − f'/f'' = 2y − c y² is infeasible; max_step must keep every iterate feasible."""
    assert 2 * y0 - c * y0**2 < 0
    problem = BARRIER
    st = solve(problem, [y0], c, TIGHT)
    assert int(st.status) == NewtonStatus.CONVERGED
    np.testing.assert_allclose(st.y, [1 / c], rtol=1e-12)
    assert float(st.f) == pytest.approx(1 + np.log(c), rel=1e-12, abs=1e-14)
    # by hand: every accepted iterate is feasible and the first step is capped at 0.9·α_max
    opts = NewtonOptions()
    s = newton_init(problem, jnp.array([y0]), c, opts)
    s1 = _step_jit(problem, s, c, opts)
    p = -(c - 1 / y0) * y0**2
    assert float(s1.last_alpha) <= 0.9 * (-y0 / p) + 1e-15
    while int(s.status) == NewtonStatus.RUNNING:
        s = _step_jit(problem, s, c, opts)
        assert float(s.y[0]) > 0


@pytest.mark.parametrize("c, y0", [(1.0, 3.0), (4.0, 2.0)])
def test_no_trial_point_leaves_feasible_set(c, y0):
    """Side-effect-free check: outside the feasible set the objective is a huge *negative*
    constant, so any infeasible trial point would pass Armijo, be accepted, and end the solve
    (zero gradient) at y < 0. With max_step the exact minimiser 1/c is found; without it, the
    same problem ends infeasible (the control shows the check can fail)."""
    st = solve(POISONED, [y0], c, TIGHT)
    assert int(st.status) == NewtonStatus.CONVERGED
    np.testing.assert_allclose(st.y, [1 / c], rtol=1e-12)
    control = solve(POISONED_UNCAPPED, [y0], c, TIGHT)
    assert float(control.y[0]) < 0


def test_nonfinite_from_infeasible_start():
    st = solve(BARRIER, [-1.0], 1.0, TIGHT)
    assert int(st.status) == NewtonStatus.NONFINITE
    assert int(st.iteration) == 0
    np.testing.assert_array_equal(st.y, [-1.0])
    # a NaN parameter too
    st = solve(ROSEN, (0.0, 0.0), (jnp.nan, 100.0))
    assert int(st.status) == NewtonStatus.NONFINITE


# --- line-search failure ---------------------------------------------------------------------

def hyperbola(y, args):
    return jnp.sum(jnp.sqrt(1.0 + y**2))


def test_line_search_failed_on_overshoot():
    """f = √(1 + y²): the Newton step from y is to −y³, so from y = 2 the full step lands at −8
    (f grows). With no backtracking allowed the line search fails; with it, Newton converges to 0."""
    problem = make_problem(hyperbola)
    st = solve(problem, [2.0], None, NewtonOptions(max_backtracks=0))
    assert int(st.status) == NewtonStatus.LINE_SEARCH_FAILED
    np.testing.assert_array_equal(st.y, [2.0])  # the failed step is not taken
    assert float(st.last_alpha) == 0.0 and int(st.iteration) == 1
    ok = solve(problem, [2.0], None)
    assert int(ok.status) == NewtonStatus.CONVERGED
    np.testing.assert_allclose(ok.y, [0.0], atol=1e-10)


def test_line_search_failed_with_wrong_gradient():
    """A gradient of the wrong sign: every trial point increases f, after max_backtracks halvings
    the step is rejected."""
    f = lambda y, args: 0.5 * jnp.sum(y**2)  # noqa: E731
    problem = make_problem(f, value_and_grad=lambda y, args: (f(y, args), -y))
    opts = NewtonOptions()
    st = solve(problem, [1.0, -1.0], None, opts)
    assert int(st.status) == NewtonStatus.LINE_SEARCH_FAILED
    assert int(st.n_backtracks) == opts.max_backtracks
    np.testing.assert_array_equal(st.y, [1.0, -1.0])


# --- vmap ------------------------------------------------------------------------------------

def test_vmap_over_starts_and_params_equals_loop():
    y0s = jnp.array([[-1.2, 1.0], [2.0, -1.0], [0.5, 0.5], [1.5, 2.0]])
    a = jnp.array([1.0, 1.0, -0.5, 0.7])
    batched = jax.jit(jax.vmap(lambda y0, a: newton_solve(ROSEN, y0, (a, 100.0))))(y0s, a)
    for k in range(len(a)):
        st = solve(ROSEN, y0s[k], (a[k], 100.0))
        assert int(batched.status[k]) == int(st.status) == NewtonStatus.CONVERGED
        assert int(batched.iteration[k]) == int(st.iteration)
        np.testing.assert_allclose(batched.y[k], st.y, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(batched.y[k], [a[k], a[k] ** 2], rtol=1e-8, atol=1e-10)
    # members stop at different iterations: the batch does not freeze or overrun them
    assert len(set(np.asarray(batched.iteration).tolist())) > 1


def test_vmap_mixed_statuses():
    y0 = jnp.array([[3.0], [-1.0], [0.5]])
    c = jnp.array([1.0, 1.0, 2.0])
    out = jax.jit(jax.vmap(lambda y, c: newton_solve(BARRIER, y, c, TIGHT)))(y0, c)
    np.testing.assert_array_equal(out.status, [NewtonStatus.CONVERGED, NewtonStatus.NONFINITE, NewtonStatus.CONVERGED])
    np.testing.assert_allclose(out.y[[0, 2], 0], [1.0, 0.5], rtol=1e-12)
    np.testing.assert_array_equal(out.y[1], [-1.0])


# --- status messages -------------------------------------------------------------------------

def test_status_messages():
    keywords = {
        NewtonStatus.RUNNING: "running",
        NewtonStatus.CONVERGED: "converged",
        NewtonStatus.MAX_ITERATIONS: "max_iterations",
        NewtonStatus.LINE_SEARCH_FAILED: "line search",
        NewtonStatus.NONFINITE: "non-finite",
        NewtonStatus.NEEDS_REFRESH: "rebuild",
        NewtonStatus.DIVERGED: "divergence",
    }
    msgs = set()
    for status, word in keywords.items():
        for code in (status, int(status), jnp.asarray(int(status), jnp.int32)):
            msg = status_message(code)
            assert isinstance(msg, str) and word in msg.lower()
        msgs.add(status_message(status))
    assert len(msgs) == len(NewtonStatus)
    with pytest.raises(ValueError):
        status_message(99)


# --- sparse linear solves --------------------------------------------------------------------

def random_spd(n, density, seed, shift=1.0):
    rng = np.random.default_rng(seed)
    M = sp.random(n, n, density=density, random_state=rng, format="csr")
    A = (M @ M.T + shift * sp.identity(n)).tocoo()
    A.sum_duplicates()
    return A


def as_sparse_matrix(A, values=None):
    return SparseMatrix(jnp.asarray(A.row, jnp.int32), jnp.asarray(A.col, jnp.int32),
                        jnp.asarray(A.data if values is None else values))


def test_sparse_solve_matches_scipy():
    A = random_spd(60, 0.05, 0)
    rng = np.random.default_rng(1)
    b = rng.standard_normal(60)
    x = sparse_solve(as_sparse_matrix(A), jnp.asarray(b))
    ref = spla.spsolve(A.tocsc(), b)
    np.testing.assert_allclose(x, ref, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(A @ np.asarray(x), b, atol=1e-10)
    np.testing.assert_allclose(sparse_matvec(as_sparse_matrix(A), jnp.asarray(ref)), A @ ref, rtol=1e-12)
    # jit gives the same
    x_jit = jax.jit(sparse_solve)(as_sparse_matrix(A), jnp.asarray(b))
    np.testing.assert_allclose(x_jit, x, rtol=1e-14)


def test_sparse_solve_vmap_equals_loop():
    A = random_spd(40, 0.08, 2)
    rng = np.random.default_rng(3)
    n_batch = 4
    shifts = np.arange(1, n_batch + 1, dtype=float)
    on_diag = (A.row == A.col).astype(float)
    V = np.stack([A.data + s * on_diag for s in shifts])  # same pattern, different values
    B = rng.standard_normal((n_batch, 40))
    rows, cols = jnp.asarray(A.row, jnp.int32), jnp.asarray(A.col, jnp.int32)
    X = jax.vmap(lambda v, b: sparse_solve(SparseMatrix(rows, cols, v), b))(jnp.asarray(V), jnp.asarray(B))
    for k in range(n_batch):
        Ak = sp.coo_matrix((V[k], (A.row, A.col)), shape=A.shape).tocsc()
        np.testing.assert_allclose(X[k], spla.spsolve(Ak, B[k]), rtol=1e-10, atol=1e-12)
    # vmap over the right-hand side only (shared matrix)
    Xr = jax.vmap(lambda b: sparse_solve(as_sparse_matrix(A), b))(jnp.asarray(B))
    np.testing.assert_allclose(Xr, spla.spsolve(A.tocsc(), B.T).T, rtol=1e-10, atol=1e-12)


def test_sparse_solve_gradient_matches_dense():
    A = random_spd(20, 0.15, 4)
    rng = np.random.default_rng(5)
    b, w = jnp.asarray(rng.standard_normal(20)), jnp.asarray(rng.standard_normal(20))
    rows, cols = jnp.asarray(A.row, jnp.int32), jnp.asarray(A.col, jnp.int32)

    def loss_sparse(v, b):
        return w @ sparse_solve(SparseMatrix(rows, cols, v), b)

    def loss_dense(v, b):
        D = jnp.zeros((20, 20)).at[rows, cols].set(v)
        return w @ jnp.linalg.solve(D, b)

    v = jnp.asarray(A.data)
    gs = jax.jit(jax.grad(loss_sparse, argnums=(0, 1)))(v, b)
    gd = jax.jit(jax.grad(loss_dense, argnums=(0, 1)))(v, b)
    for a, d in zip(gs, gd):
        np.testing.assert_allclose(a, d, rtol=1e-9, atol=1e-12)


def test_require_float64():
    require_float64()  # conftest enables float64
    with jax.enable_x64(False):
        with pytest.raises(RuntimeError):
            require_float64()


# --- PSD-projected Hessian and refresh requests ---------------------------------------------

def test_negative_curvature_uses_psd_hessian_when_offered():
    """With hessian_psd = |H| (a PSD replacement), the indefinite start uses it instead of the
    gradient fallback and still finds the minimiser 1/√2 of y⁴ − y²."""
    base = make_problem(double_well)
    problem = base._replace(hessian_psd=lambda y, a: jnp.abs(jax.hessian(double_well)(y, a)))
    st = solve(problem, [0.1], None)
    assert int(st.status) == NewtonStatus.CONVERGED
    assert int(st.n_projected) >= 1 and int(st.n_fallback) == 0
    np.testing.assert_allclose(st.y, [1 / np.sqrt(2)], rtol=1e-10)


def test_refresh_stops_the_solve_and_resuming_converges():
    """refresh(y) true once y has moved more than 0.3 from its start: NEEDS_REFRESH, then a
    resumed solve from state.y with the new reference reaches the known minimiser."""
    def f(y, c):
        return jnp.sum((y - 1.0) ** 2) + 0.1 * jnp.sum(y**4)

    def refresh(y, c):
        return jnp.max(jnp.abs(y - c)) > 0.3

    problem = make_problem(f)._replace(refresh=refresh)
    st = solve(problem, [-2.0], jnp.asarray([-2.0]))
    assert int(st.status) == NewtonStatus.NEEDS_REFRESH
    assert abs(float(st.y[0]) + 2.0) > 0.3
    for _ in range(20):
        if int(st.status) != NewtonStatus.NEEDS_REFRESH:
            break
        st = solve(problem, st.y, st.y)
    assert int(st.status) == NewtonStatus.CONVERGED
    # minimiser of (y-1)^2 + 0.1 y^4: 2(y-1) + 0.4 y^3 = 0
    root = np.roots([0.4, 0, 2, -2])
    y_star = root[np.isreal(root)].real[0]
    np.testing.assert_allclose(st.y, [y_star], rtol=1e-8)


# --- zero feasible step and divergence -------------------------------------------------------

def test_zero_feasible_step_fails_at_once():
    """max_step = 0 (a point already on a barrier's singularity): the old line search accepted
    α = 0 as a 'flat' step and spun in place to max_iterations; it must fail on iteration 1."""
    problem = make_problem(quadratic, max_step=lambda y, p, args: jnp.zeros(()))
    A, b = jnp.eye(2), jnp.ones(2)
    st = solve(problem, [3.0, 3.0], (A, b))
    assert int(st.status) == NewtonStatus.LINE_SEARCH_FAILED
    assert int(st.iteration) == 1
    np.testing.assert_array_equal(st.y, [3.0, 3.0])


def test_divergence_stops_the_solve():
    """f = −k y²/2 (unbounded below) with a positive-definite model Hessian k: every Newton
    step doubles y (p = y) and passes Armijo, so |∇f| = k|y| doubles each iteration. With
    divergence = 10 the solve stops DIVERGED once |∇f| > 10·max(|∇f₀|, 1) = 30, i.e. at
    iteration 4 (residual 3·2⁴ = 48); without the test it would run to max_iterations."""
    k = 3.0
    f = lambda y, args: -0.5 * k * jnp.sum(y**2)  # noqa: E731
    problem = make_problem(f, hessian=lambda y, args: k * jnp.eye(y.size))
    st = solve(problem, [1.0], None, NewtonOptions(divergence=10.0, max_iterations=50))
    assert int(st.status) == NewtonStatus.DIVERGED
    assert int(st.iteration) == 4
    np.testing.assert_allclose(float(st.residual), 48.0, rtol=1e-12)
    st = solve(problem, [1.0], None, NewtonOptions(divergence=np.inf, max_iterations=20))
    assert int(st.status) == NewtonStatus.MAX_ITERATIONS


# --- residual at its round-off floor -------------------------------------------------------

def stiff_quadratic(y, args):
    A, b = args  # ∇f = A·y − b carries round-off ≈ ‖A‖·ε·|y|
    return 0.5 * y @ A @ y - b @ y


STIFF = make_problem(stiff_quadratic)


def test_convergence_at_round_off_floor():
    # A ≈ 1e12·(I + small SPD), minimiser c ≈ 1: the gradient A·y − b carries round-off
    # ≈ 1e12·ε ≈ 1e-4, so with residual scale 1 neither rtol nor floor_rtol can be met; with
    # scale 1e4 the floor criterion (full Newton step at round-off, residual ≤ 1e-7·1e4)
    # stops it
    rng = np.random.default_rng(0)
    M = rng.normal(size=(50, 50))
    A = 1e12 * (np.eye(50) + 0.01 * M @ M.T)
    c = rng.uniform(0.5, 1.5, 50)
    args = (jnp.asarray(A), jnp.asarray(A @ c))
    prob = STIFF._replace(residual_scale=lambda a: 1e4)
    st = solve(prob, np.zeros(50), args, NewtonOptions(rtol=1e-12, floor_rtol=1e-7))
    assert int(st.status) == NewtonStatus.CONVERGED
    assert 1e-12 < float(st.residual) <= 1e-7   # above rtol: stopped by the floor test
    np.testing.assert_allclose(np.asarray(st.y), c, rtol=0, atol=1e-13)
    # without the floor test the same solve spins until max_iterations
    st = solve(prob, np.zeros(50), args, NewtonOptions(rtol=1e-12, floor_rtol=0.0,
                                                       max_iterations=20))
    assert int(st.status) == NewtonStatus.MAX_ITERATIONS
    # a residual above floor_rtol is never called converged, even with a round-off step
    st = solve(STIFF, np.zeros(50), args, NewtonOptions(rtol=1e-12, max_iterations=20))
    assert int(st.status) == NewtonStatus.MAX_ITERATIONS


def test_retract_path_is_used_by_the_line_search():
    # minimise (|y| − 2)² + 0.1·(angle − 1)² in the plane along the unit-speed polar path:
    # the solver must converge to the known minimiser (r = 2, angle = 1) with curved trial
    # points, and every accepted iterate lies on such a path (radius changes only radially)
    def f(y, args):
        r = jnp.linalg.norm(y)
        return (r - 2.0) ** 2 + 0.1 * (jnp.arctan2(y[1], y[0]) - 1.0) ** 2

    from jaxgrow.contact import polar_step

    prob = make_problem(f)._replace(
        retract=lambda y, p, a, args: polar_step(y[None], p[None], a)[0])
    st = solve(prob, (1.0, 0.2), None)
    assert int(st.status) == NewtonStatus.CONVERGED
    np.testing.assert_allclose(np.asarray(st.y), 2.0 * np.array([np.cos(1.0), np.sin(1.0)]),
                               atol=1e-10)


# --- projected paths and the projected-Newton phase -----------------------------------------

def test_clipped_path_holds_back_one_coordinate_and_lets_the_other_take_its_step():
    # f = −ln(1 − y₀) − 2y₀ + (y₁ − 5)²: minimiser (1/2, 5). From 0 the Newton step is (1, 5);
    # the projected path caps y₀ at 90 % of its gap to the barrier (0.9) and keeps y₁'s full
    # step, which a step bound on the straight line (α ≤ 0.9·1) would have cut to 4.5
    def f(y, args):
        return jnp.where(y[0] < 1, -jnp.log1p(-jnp.minimum(y[0], 1 - 1e-300)), jnp.inf) \
            - 2 * y[0] + (y[1] - 5.0) ** 2

    def retract(y, p, a, args):
        t = y + a * p
        return t.at[0].set(jnp.minimum(t[0], y[0] + 0.9 * (1.0 - y[0])))

    prob = make_problem(f)._replace(retract=retract, clipped=True)
    s1 = _step_jit(prob, newton_init(prob, jnp.zeros(2), None), None, NewtonOptions())
    np.testing.assert_allclose(np.asarray(s1.y), [0.9, 5.0], rtol=1e-14)
    assert float(s1.last_alpha) == 1.0
    st = solve(prob, [0.0, 0.0], None)
    assert int(st.status) == NewtonStatus.CONVERGED
    np.testing.assert_allclose(np.asarray(st.y), [0.5, 5.0], atol=1e-9)
    # the rule judges the actual change: a path that moves uphill is never accepted
    bad = make_problem(lambda y, a: jnp.sum((y - 1.0) ** 2))._replace(
        retract=lambda y, p, a, args: y - a * p, clipped=True)
    s = _step_jit(bad, newton_init(bad, jnp.zeros(2), None), None, NewtonOptions())
    assert int(s.status) == NewtonStatus.LINE_SEARCH_FAILED


def cosh_problem():
    # f = cosh(y − 1): minimiser 1; hessian_psd = 2H is a positive model giving half steps
    f = lambda y, a: jnp.sum(jnp.cosh(y - 1.0))  # noqa: E731
    return make_problem(f)._replace(hessian_psd=lambda y, a: 2.0 * jax.hessian(f)(y, a))


def test_psd_model_first_above_psd_rtol_then_exact_newton():
    prob = cosh_problem()
    opts = NewtonOptions(psd_rtol=1e-4, max_iterations=100)
    st = solve(prob, [4.0], None, opts)
    assert int(st.status) == NewtonStatus.CONVERGED
    np.testing.assert_allclose(np.asarray(st.y), [1.0], atol=1e-12)
    # replay: the model is used exactly while the residual at the start of an iteration is
    # above psd_rtol; each such step halves sinh(y − 1) to first order
    s, n_above = newton_init(prob, jnp.asarray([4.0]), None, opts), 0
    while int(s.status) == NewtonStatus.RUNNING:
        n_above += int(float(s.residual) > 1e-4)
        s = _step_jit(prob, s, None, opts)
    assert int(st.n_projected) == n_above and 15 <= n_above <= 20
    assert int(st.iteration) - n_above <= 3  # exact Newton from 1e-4: quadratic
    # default psd_rtol = inf: the model is never used (H is positive definite here)
    st0 = solve(prob, [4.0], None)
    assert int(st0.n_projected) == 0 and int(st0.iteration) < n_above


def test_psd_phase_with_a_sparse_solver_under_vmap():
    # the two-attempt direction search must keep a sparse pattern unbatched under vmap
    n = 6
    rows, cols = np.nonzero(np.eye(n) + np.eye(n, k=1) + np.eye(n, k=-1))
    lap = 2 * np.eye(n) - np.eye(n, k=1) - np.eye(n, k=-1)
    c = jnp.asarray(np.linspace(1.0, 2.0, n))

    def f(y, a):
        return 0.5 * y @ (jnp.asarray(lap) @ y) + jnp.sum(a * jnp.cosh(y - c))

    def hess(scale):
        def h(y, a):
            return SparseMatrix(jnp.asarray(rows, jnp.int32), jnp.asarray(cols, jnp.int32),
                                scale * jax.hessian(f)(y, a)[rows, cols])
        return h

    prob = NewtonProblem(value=f, value_and_grad=jax.value_and_grad(f), hessian=hess(1.0),
                         hessian_psd=hess(2.0), linear_solve=sparse_solve,
                         residual_scale=lambda a: 1.0)
    opts = NewtonOptions(psd_rtol=1e-3, max_iterations=100)
    a = jnp.asarray([0.5, 1.0, 2.0])
    batched = jax.jit(jax.vmap(lambda ai: newton_solve(prob, jnp.zeros(n), ai, opts)))(a)
    for i in range(3):
        one = solve(prob, np.zeros(n), a[i], opts)
        assert int(one.status) == NewtonStatus.CONVERGED and int(one.n_projected) > 0
        np.testing.assert_allclose(np.asarray(batched.y[i]), np.asarray(one.y), atol=1e-12)
        assert int(batched.n_projected[i]) == int(one.n_projected)
        g = jax.grad(f)(one.y, a[i])
        assert float(jnp.linalg.norm(g)) < 1e-9


# ---------------------------------------------------------------- inertia correction
def _double_well():
    """f(x, y) = x²/2 + y⁴/4 − y²/2 + 0.01·y: a saddle near (0, 0.01) and minima near
    y = ±1 (the roots of y³ − y + 0.01 = 0); H = diag(1, 3y² − 1) is indefinite for
    |y| < 1/√3."""
    def f(v, args):
        x, y = v[0], v[1]
        return 0.5 * x ** 2 + 0.25 * y ** 4 - 0.5 * y ** 2 + 0.01 * y

    def inertia_solve(H, rhs, delta, args):
        A = H + delta * jnp.eye(2)
        return jnp.linalg.solve(A, rhs), jnp.sum(jnp.linalg.eigvalsh(A) < 0).astype(jnp.int32)

    base = make_problem(f)
    return base, base._replace(inertia_solve=inertia_solve)


def test_inertia_corrected_newton_goes_downhill_from_a_saddle_to_the_minimum():
    base, corrected = _double_well()
    y0 = jnp.array([0.3, 0.0])  # H indefinite here
    opts = NewtonOptions(rtol=1e-12, max_iterations=100)
    st = solve(corrected, y0, None, opts)
    assert int(st.status) == NewtonStatus.CONVERGED
    roots = np.roots([1.0, 0.0, -1.0, 0.01])
    y_min = float(np.min(roots.real))  # the lower well (the tilt +0.01·y favours y < 0)
    assert abs(float(st.y[1]) - y_min) < 1e-10 and abs(float(st.y[0])) < 1e-10
    assert int(st.n_shifted) >= 1 and float(st.shift) == 0.0  # ends with exact Newton steps
    assert int(st.n_factorizations) >= int(st.iteration) + int(st.n_shifted)
    assert 3 * float(st.y[1]) ** 2 - 1 > 0  # a minimum: H = diag(1, 3y² − 1) definite
    # 1e-6 above the saddle, where exact Newton's y-step −f'(y)/f''(y) points back at it, the
    # shifted direction −(H + δI)⁻¹∇f leaves it downhill, into the upper well
    saddle = float(np.sort(roots.real)[1])
    near = solve(corrected, jnp.array([1e-3, saddle + 1e-6]), None, opts)
    assert int(near.status) == NewtonStatus.CONVERGED
    assert abs(float(near.y[1]) - float(np.max(roots.real))) < 1e-10


def test_inertia_corrected_newton_is_exact_newton_where_the_hessian_is_definite():
    # started inside the well (H positive definite), every direction is the exact Newton one:
    # same iterates to round-off as the plain solver, no shift ever taken
    base, corrected = _double_well()
    y0 = jnp.array([0.2, -1.3])
    opts = NewtonOptions(rtol=1e-12, max_iterations=50)
    a, b = solve(base, y0, None, opts), solve(corrected, y0, None, opts)
    assert int(b.n_shifted) == 0 and int(a.iteration) == int(b.iteration)
    np.testing.assert_allclose(np.asarray(b.y), np.asarray(a.y), rtol=0, atol=1e-14)
