"""The linear-solver backends (jaxgrow.solvers.linear and its backends) against NumPy's dense
solves and eigenvalues, central finite differences, and each other."""

import platform
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgrow
from jaxgrow.solvers.backends import LINEAR_SOLVERS, default_linear_solver, linear_solver
from jaxgrow.solvers.linear import LinearResult, SparseMatrix

#: the default install brings PARDISO on x86-64 Linux (conftest stops the session where it does
#: not load); there is no oneMKL build for other machines, and there its tests do not apply
MKL_PLATFORM = platform.machine() == "x86_64" and sys.platform == "linux"
needs_mkl = pytest.mark.skipif(not MKL_PLATFORM, reason=f"no oneMKL for {platform.machine()}")
BACKENDS = [pytest.param("pardiso", marks=needs_mkl), "klu", "dense", "spsolve"]


def _indefinite_grid(n_side=7, shift=3.0, seed=0):
    """A symmetric indefinite sparse matrix: 2-D 5-point Laplacian (eigenvalues in (0, 8))
    minus 3·I, plus a random symmetric perturbation on the same pattern. COO, unique entries."""
    n = n_side * n_side
    rows, cols = [], []
    for i in range(n_side):
        for j in range(n_side):
            k = i * n_side + j
            for di, dj in ((0, 0), (1, 0), (-1, 0), (0, 1), (0, -1)):
                ii, jj = i + di, j + dj
                if 0 <= ii < n_side and 0 <= jj < n_side:
                    rows.append(k)
                    cols.append(ii * n_side + jj)
    rows, cols = np.array(rows), np.array(cols)
    rng = np.random.default_rng(seed)
    dense = np.zeros((n, n))
    dense[rows, cols] = np.where(rows == cols, 4.0 - shift, -1.0)
    noise = np.zeros((n, n))
    noise[rows, cols] = 0.1 * rng.standard_normal(rows.size)
    dense += 0.5 * (noise + noise.T)
    order = np.lexsort((cols, rows))  # row-major sorted, as every pattern of the package
    rows, cols = rows[order], cols[order]
    return SparseMatrix(jnp.asarray(rows, jnp.int32), jnp.asarray(cols, jnp.int32),
                        jnp.asarray(dense[rows, cols])), dense


@pytest.mark.parametrize("name", BACKENDS)
def test_solve_matches_dense_solve_indefinite_jit_and_vmap(name):
    solver = linear_solver(name)
    A, dense = _indefinite_grid()
    ev = np.linalg.eigvalsh(dense)
    assert ev.min() < 0 < ev.max()  # really indefinite
    rng = np.random.default_rng(1)
    b = rng.standard_normal(dense.shape[0])
    x = jax.jit(solver.solve)(A, jnp.asarray(b))
    np.testing.assert_allclose(np.asarray(x), np.linalg.solve(dense, b), rtol=1e-10, atol=1e-12)
    B = rng.standard_normal((dense.shape[0], 3))  # several right-hand sides at once
    X = jax.jit(solver.solve)(A, jnp.asarray(B))
    np.testing.assert_allclose(np.asarray(X), np.linalg.solve(dense, B), rtol=1e-10, atol=1e-12)
    # vmap over the values (the same pattern): each system solved with its own matrix
    scales = jnp.asarray([1.0, 2.0, -0.5])
    batched = jax.jit(jax.vmap(lambda s: solver.solve(
        SparseMatrix(A.rows, A.cols, s * A.values), jnp.asarray(b))))(scales)
    for k, s in enumerate(np.asarray(scales)):
        np.testing.assert_allclose(np.asarray(batched[k]), np.linalg.solve(s * dense, b),
                                   rtol=1e-10, atol=1e-12)
    # a kept factorization solves again and again (the eigen-solver's use)
    def twice(A, b):
        f = solver.factor(A, b.shape[0])
        x1 = solver.solve_factored(f, b)
        x2 = solver.solve_factored(f, x1)
        return solver.release(f, (x1, x2, f.result))
    x1, x2, result = jax.jit(twice)(A, jnp.asarray(b))
    assert int(result) == LinearResult.SUCCESSFUL
    np.testing.assert_allclose(np.asarray(x2), np.linalg.solve(dense @ dense, b), rtol=1e-9)


@pytest.mark.parametrize("name", BACKENDS)
def test_derivatives_match_central_differences(name):
    solver = linear_solver(name)
    A, dense = _indefinite_grid(n_side=5)
    rng = np.random.default_rng(2)
    b = jnp.asarray(rng.standard_normal(dense.shape[0]))
    w = jnp.asarray(rng.standard_normal(dense.shape[0]))
    # a symmetric perturbation direction of the values (the matrix must stay symmetric)
    rows, cols = np.asarray(A.rows), np.asarray(A.cols)
    d = np.zeros_like(dense)
    d[rows, cols] = rng.standard_normal(rows.size)
    d = 0.5 * (d + d.T)
    dv = jnp.asarray(d[rows, cols])
    db = jnp.asarray(rng.standard_normal(dense.shape[0]))

    def loss(v, bb):
        return jnp.dot(w, solver.solve(SparseMatrix(A.rows, A.cols, v), bb))

    gv, gb = jax.grad(loss, argnums=(0, 1))(A.values, b)
    h = 1e-6
    fd_v = (loss(A.values + h * dv, b) - loss(A.values - h * dv, b)) / (2 * h)
    fd_b = (loss(A.values, b + h * db) - loss(A.values, b - h * db)) / (2 * h)
    assert float(jnp.dot(gv, dv)) == pytest.approx(float(fd_v), rel=1e-6)
    assert float(jnp.dot(gb, db)) == pytest.approx(float(fd_b), rel=1e-6)
    # forward mode: the directional derivative equals the same difference quotient
    _, jv = jax.jvp(loss, (A.values, b), (dv, db))
    assert float(jv) == pytest.approx(float(fd_v + fd_b), rel=1e-6)
    # the gradient of a dense solve (NumPy: dL/dA = −λ xᵀ with A λ = w), on the pattern
    x = np.linalg.solve(dense, np.asarray(b))
    lam = np.linalg.solve(dense.T, np.asarray(w))
    np.testing.assert_allclose(np.asarray(gv), -lam[rows] * x[cols], rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("name", [pytest.param("pardiso", marks=needs_mkl), "dense"])
@pytest.mark.parametrize("seed", range(5))
def test_inertia_equals_the_count_of_negative_eigenvalues(name, seed):
    """Symmetric indefinite matrices with 0 to ~40 % negative eigenvalues."""
    solver = linear_solver(name)
    assert solver.provides_inertia
    A, dense = _indefinite_grid(n_side=6 + seed, shift=1.0 + 1.5 * seed, seed=seed)
    n_neg, result = jax.jit(solver.inertia, static_argnums=1)(A, dense.shape[0])
    assert int(result) == LinearResult.SUCCESSFUL
    assert int(n_neg) == int(np.sum(np.linalg.eigvalsh(dense) < 0))


@pytest.mark.parametrize("name", ["klu", "spsolve"])
def test_backends_without_inertia_say_so(name):
    solver = linear_solver(name)
    A, dense = _indefinite_grid(n_side=4)
    n_neg, result = solver.inertia(A, dense.shape[0])
    assert not solver.provides_inertia and int(n_neg) == -1
    assert int(result) == LinearResult.SUCCESSFUL


@needs_mkl
def test_bad_matrices_are_refused_with_a_reason():
    solver = linear_solver("pardiso")
    A, dense = _indefinite_grid(n_side=4)
    n = dense.shape[0]
    rows, cols = np.asarray(A.rows), np.asarray(A.cols)
    v = np.asarray(A.values).copy()
    k = int(np.nonzero(rows < cols)[0][0])
    v[k] += 1.0  # breaks A_ij = A_ji
    bad = SparseMatrix(A.rows, A.cols, jnp.asarray(v))
    assert int(solver.factor(bad, n).result) == LinearResult.NOT_SYMMETRIC
    assert np.isnan(np.asarray(solver.solve(bad, jnp.ones(n)))).all()
    assert "not symmetric" in LinearResult.NOT_SYMMETRIC.message
    keep = np.nonzero(~((rows == 0) & (cols == 0)))[0]  # drop the first diagonal entry
    with pytest.raises(ValueError, match="structurally symmetric"):
        solver.factor(SparseMatrix(A.rows[keep], A.cols[keep], A.values[keep]), n)
    keep = np.nonzero(~((rows == 0) & (cols == 1)))[0]  # and an entry without its transpose
    keep = keep[keep != np.nonzero((rows == 1) & (cols == 1))[0][0]]  # (parity kept even)
    f = jax.jit(solver.factor, static_argnums=1)(
        SparseMatrix(A.rows[keep], A.cols[keep], A.values[keep]), n)
    assert int(f.result) == LinearResult.PATTERN and int(f.n_negative) == -1
    with pytest.raises(ValueError, match="pardiso, klu, dense, spsolve"):
        linear_solver("umfpack")
    with pytest.raises(ValueError, match="at most"):
        linear_solver("dense").solve(A, jnp.ones(5000))


def test_growth_path_is_the_same_with_every_backend():
    """Smooth path (A/B 0.6 to g = 1.1, 48×6): the same iterations and states to round-off;
    and the state is the closed-form one (the model, not just the solvers, agree)."""
    mesh = jaxgrow.annulus_mesh(0.6, n_theta=48, n_r=6)
    names = ["klu", "dense"] + (["pardiso"] if MKL_PLATFORM else [])
    paths = {ls: jaxgrow.ConfinedTube(mesh, linear_solver=ls).grow(1.1, dg=0.02)
             for ls in names}
    a = paths["klu"]
    for name, b in paths.items():
        assert b.status == "converged"
        assert b.newton_iterations == a.newton_iterations, name
        du = max(float(np.abs(np.asarray(x) - np.asarray(y)).max()) for x, y in zip(a.u, b.u))
        assert du < 1e-10, name
        assert b.inner_radius[-1] == pytest.approx(b.inner_radius_theory[-1], rel=3e-3)
        if linear_solver(name).provides_inertia:  # stable all along: no negative eigenvalue
            assert b.extra["hessian_negative"] == [0] * len(b.g) and b.inertia_changes == []
    assert "hessian_negative" not in a.extra  # KLU does not reveal it
    with pytest.raises(ValueError, match="linear_solver"):
        jaxgrow.ConfinedTube(mesh, linear_solver="lu")


def test_default_backend_and_its_reason(monkeypatch):
    name, reason = default_linear_solver()
    assert name in LINEAR_SOLVERS and reason
    if MKL_PLATFORM:
        assert name == "pardiso"
    monkeypatch.setattr(platform, "machine", lambda: "aarch64")
    assert default_linear_solver() == ("klu", "PARDISO (Intel oneMKL) has no build for aarch64")
    tube = jaxgrow.ConfinedTube(jaxgrow.annulus_mesh(0.6, n_theta=16, n_r=2))
    assert (tube.linear_solver, tube.linear_solver_reason) == ("klu", default_linear_solver()[1])


@needs_mkl
def test_thread_count_is_fixed_for_repeatable_results():
    """MKL's dynamic threading changes the thread count with the load, and the thread count
    changes the last bits; the backend switches it off and runs PARDISO's reproducible mode
    with the fixed count."""
    from pardiso_mkl_jax import _mkl_loader

    from jaxgrow.solvers.pardiso import _options, mkl_threads

    A, dense = _indefinite_grid(n_side=4)
    x1 = np.asarray(linear_solver("pardiso").solve(A, jnp.ones(dense.shape[0])))
    lib = _mkl_loader.libmkl_rt
    assert lib.MKL_Get_Dynamic() == 0
    assert dict(_options())[33] == mkl_threads() == lib.MKL_Get_Max_Threads() >= 1
    x2 = np.asarray(linear_solver("pardiso").solve(A, jnp.ones(dense.shape[0])))
    assert np.array_equal(x1, x2)


@needs_mkl
def test_tube_inertia_equals_eigvalsh_on_20_states_including_past_a_fold():
    """The factorization's inertia of the tube's Hessian (PARDISO LDLᵀ) against NumPy's eigvalsh
    of the same assembled matrix: 10 states of the thin tube's arc-length path up to and past
    its fold, and 10 of them evaluated at a random other g in [1, 2.4] (strongly indefinite
    Hessians); plus the self-contact Hessian (its padding unknowns) at two states."""
    from jaxgrow.contact_tube import ContactTube

    mesh = jaxgrow.annulus_mesh(0.9, n_theta=48, n_r=6).with_imperfection(0.01, seed=0)
    tube = jaxgrow.ConfinedTube(mesh, linear_solver="pardiso")
    path = tube.follow(2.2, ds=0.05, ds_max=0.1,
                       stop=lambda pt: "past the fold" if float(pt.tlam) < 0 else None)
    assert path.message == "past the fold" and path.inertia_changes
    picks = np.unique(np.linspace(0, len(path.g) - 1, 10).round().astype(int))
    picks = np.unique(np.concatenate([picks[:-2], [len(path.g) - 2, len(path.g) - 1]]))
    rng = np.random.default_rng(0)
    cases = [(path.u[i].ravel(), path.g[i]) for i in picks]
    cases += [(path.u[i].ravel(), float(rng.uniform(1.0, 2.4))) for i in picks]
    hess = jax.jit(lambda y, g: tube.hessian(y, tube.params, tube.growth(g)))
    counts = []
    for y, g in cases:
        H = hess(jnp.asarray(y), g)
        dense = np.zeros((y.size, y.size))
        dense[np.asarray(H.rows), np.asarray(H.cols)] = np.asarray(H.values)
        ev = np.linalg.eigvalsh(dense)
        expected = int(np.sum(ev < 0))
        assert tube.hessian_inertia(y, g) == expected, (g, expected)
        counts.append(expected)
    assert len(cases) >= 18 and 0 in counts and 1 in counts and max(counts) > 20
    ctube = ContactTube(mesh, linear_solver="pardiso")
    for i in (0, len(path.g) - 1):
        y, g = jnp.asarray(path.u[i].ravel()), path.g[i]
        args = ctube.steps().continuation_args(y, ctube.params)
        Hc, n_total = jax.jit(lambda y, a: ctube.steps().stability_operators(
            y, ctube.params, g, a))(y, args)
        dense = np.zeros((int(n_total),) * 2)
        dense[np.asarray(Hc.rows), np.asarray(Hc.cols)] = np.asarray(Hc.values)
        assert ctube.hessian_inertia(y, g, args=args) == int(np.sum(np.linalg.eigvalsh(dense) < 0))


def test_environment_variable_chooses_the_default(monkeypatch):
    monkeypatch.setenv("JAXGROW_LINEAR_SOLVER", "dense")
    assert default_linear_solver()[0] == "dense"
    tube = jaxgrow.ConfinedTube(jaxgrow.annulus_mesh(0.6, n_theta=16, n_r=2))
    assert tube.linear_solver == "dense" and "JAXGROW_LINEAR_SOLVER" in tube.linear_solver_reason
    monkeypatch.setenv("JAXGROW_LINEAR_SOLVER", "lu")
    with pytest.raises(ValueError, match="JAXGROW_LINEAR_SOLVER must be one of"):
        default_linear_solver()


@pytest.mark.parametrize("name", [pytest.param("pardiso", marks=needs_mkl), "dense", "klu"])
def test_solve_with_inertia_matches_dense_solve_and_eigenvalue_count(name):
    M, A = _indefinite_grid(shift=2.0, seed=3)
    n = A.shape[0]
    rhs = jnp.asarray(np.random.default_rng(1).standard_normal(n))
    solver = linear_solver(name)
    x, n_neg, result = jax.jit(solver.solve_inertia)(M, rhs)
    assert int(result) == LinearResult.SUCCESSFUL
    np.testing.assert_allclose(np.asarray(x), np.linalg.solve(A, np.asarray(rhs)), rtol=1e-9,
                               atol=1e-12)
    expected = int(np.sum(np.linalg.eigvalsh(A) < 0)) if solver.provides_inertia else -1
    assert int(n_neg) == expected


@needs_mkl
@pytest.mark.parametrize("model", ["ConfinedTube", "ContactTube"])
def test_continuation_off_a_bifurcation_solves_with_klu(model, monkeypatch):
    """A switched branch is continued with the backend's ``near_bifurcation`` solver (KLU for
    PARDISO, whose solves corrupted the heap there), for the wall-only and the self-contact
    tube alike; either way the solve leaves an H-residual at round-off."""
    from jaxgrow.solvers.klu import KLU

    calls = []
    klu_solve = KLU.solve
    monkeypatch.setattr(KLU, "solve", lambda self, H, b: calls.append(1) or klu_solve(self, H, b))
    mesh = jaxgrow.annulus_mesh(0.6, n_theta=24, n_r=3).with_imperfection(0.01, seed=0)
    tube = getattr(jaxgrow, model)(mesh, linear_solver="pardiso")
    y = jnp.asarray(jaxgrow.ConfinedTube(mesh).grow(1.05, dg=0.05).u[-1]).ravel()
    g = 1.05
    args = (tube.params,) if model == "ConfinedTube" else (tube.params, tube.build_contact(y))
    solved = {}
    for on_branch in (False, True):
        problem = tube.continuation_problem(on_branch=on_branch)
        H = problem.jacobian(y, g, args)
        n = max(int(H.rows.max()), int(H.cols.max())) + 1
        A = np.zeros((n, n))
        np.add.at(A, (np.asarray(H.rows), np.asarray(H.cols)), np.asarray(H.values))
        A = A[: y.shape[0], : y.shape[0]]  # the real unknowns (no dummies)
        rhs = A @ np.random.default_rng(1).standard_normal(y.shape[0])
        n_before = len(calls)
        solved[on_branch] = np.asarray(problem.linear_solve(H, jnp.asarray(rhs)))
        assert (len(calls) > n_before) is on_branch
        # the H-residual, which the tube's near-free rotation does not make ill-conditioned
        assert np.linalg.norm(A @ solved[on_branch] - rhs) < 1e-9 * np.linalg.norm(rhs)
