"""The optional PARDISO backend (jaxgrow.solvers.pardiso) against dense solves, central finite
differences and the KLU backend on the same problems."""

import platform

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgrow
from jaxgrow.solvers.linear import SparseMatrix, linear_solver, sparse_solve
from jaxgrow.solvers.pardiso import PardisoError, clear_pardiso_cache, pardiso_solve

#: the test extra installs MKL on x86-64 (conftest stops the session where it is missing); it has
#: no wheel for other machines, and there these tests do not apply
MKL_PLATFORM = platform.machine() in ("x86_64", "AMD64")
pytestmark = pytest.mark.skipif(not MKL_PLATFORM, reason=f"no MKL wheel for {platform.machine()}")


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
    return SparseMatrix(jnp.asarray(rows, jnp.int32), jnp.asarray(cols, jnp.int32),
                        jnp.asarray(dense[rows, cols])), dense


def test_solve_matches_dense_solve_indefinite_jit_and_vmap():
    A, dense = _indefinite_grid()
    ev = np.linalg.eigvalsh(dense)
    assert ev.min() < 0 < ev.max()  # really indefinite
    rng = np.random.default_rng(1)
    b = rng.standard_normal(dense.shape[0])
    x = jax.jit(pardiso_solve)(A, jnp.asarray(b))
    np.testing.assert_allclose(np.asarray(x), np.linalg.solve(dense, b), rtol=1e-10, atol=1e-12)
    # several right-hand sides at once
    B = rng.standard_normal((dense.shape[0], 3))
    X = pardiso_solve(A, jnp.asarray(B))
    np.testing.assert_allclose(np.asarray(X), np.linalg.solve(dense, B), rtol=1e-10, atol=1e-12)
    # vmap over the values (the same pattern): each system solved with its own matrix
    scales = jnp.asarray([1.0, 2.0, -0.5])
    batched = jax.vmap(lambda s: pardiso_solve(SparseMatrix(A.rows, A.cols, s * A.values),
                                               jnp.asarray(b)))(scales)
    for k, s in enumerate(np.asarray(scales)):
        np.testing.assert_allclose(np.asarray(batched[k]), np.linalg.solve(s * dense, b),
                                   rtol=1e-10, atol=1e-12)


def test_vjp_matches_central_differences():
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
        return jnp.dot(w, pardiso_solve(SparseMatrix(A.rows, A.cols, v), bb))

    gv, gb = jax.grad(loss, argnums=(0, 1))(A.values, b)
    h = 1e-6
    fd_v = (loss(A.values + h * dv, b) - loss(A.values - h * dv, b)) / (2 * h)
    fd_b = (loss(A.values, b + h * db) - loss(A.values, b - h * db)) / (2 * h)
    assert float(jnp.dot(gv, dv)) == pytest.approx(float(fd_v), rel=1e-6)
    assert float(jnp.dot(gb, db)) == pytest.approx(float(fd_b), rel=1e-6)
    # and the same gradient as the KLU backend (a second, independent solver)
    gv_klu = jax.grad(lambda v: jnp.dot(w, sparse_solve(SparseMatrix(A.rows, A.cols, v), b)))(
        A.values)
    np.testing.assert_allclose(np.asarray(gv), np.asarray(gv_klu), rtol=1e-8, atol=1e-10)


def test_bad_matrices_are_refused_with_a_reason():
    A, dense = _indefinite_grid(n_side=4)
    rows, cols = np.asarray(A.rows), np.asarray(A.cols)
    v = np.asarray(A.values).copy()
    k = int(np.nonzero(rows < cols)[0][0])
    v[k] += 1.0  # breaks A_ij = A_ji
    with pytest.raises(Exception, match="not symmetric"):
        jax.block_until_ready(pardiso_solve(SparseMatrix(A.rows, A.cols, jnp.asarray(v)),
                                            jnp.ones(dense.shape[0])))
    keep = np.nonzero(~((rows == 0) & (cols == 0)))[0]  # drop the first diagonal entry
    with pytest.raises(Exception, match="diagonal"):
        jax.block_until_ready(pardiso_solve(
            SparseMatrix(A.rows[keep], A.cols[keep], A.values[keep]), jnp.ones(dense.shape[0])))
    with pytest.raises(ValueError, match="klu, pardiso"):
        linear_solver("umfpack")


def test_cache_release_then_solve_again():
    A, dense = _indefinite_grid(n_side=6, seed=3)
    b = np.arange(dense.shape[0], dtype=float)
    x1 = np.asarray(pardiso_solve(A, jnp.asarray(b)))
    clear_pardiso_cache()
    x2 = np.asarray(pardiso_solve(A, jnp.asarray(b)))
    ref = np.linalg.solve(dense, b)
    np.testing.assert_allclose(x1, ref, rtol=1e-10)
    np.testing.assert_allclose(x2, ref, rtol=1e-10)


def test_growth_path_equals_the_klu_path():
    mesh = jaxgrow.annulus_mesh(0.6, n_theta=48, n_r=6)
    paths = {ls: jaxgrow.ConfinedTube(mesh, linear_solver=ls).grow(1.1, dg=0.02)
             for ls in ("klu", "pardiso")}
    a, b = paths["klu"], paths["pardiso"]
    assert a.status == b.status == "converged"
    assert a.newton_iterations == b.newton_iterations
    du = max(float(np.abs(np.asarray(x) - np.asarray(y)).max()) for x, y in zip(a.u, b.u))
    assert du < 1e-10
    # and the state is the closed-form one (the model, not just the two solvers, agree)
    assert b.inner_radius[-1] == pytest.approx(b.inner_radius_theory[-1], rel=3e-3)
    with pytest.raises(ValueError, match="linear_solver"):
        jaxgrow.ConfinedTube(mesh, linear_solver="lu")


def test_thread_count_is_fixed_for_repeatable_results():
    """MKL's dynamic threading changes the thread count with the load, and the thread count
    changes the last bits (3 of 9 new processes differed by 7.6e-5 on the core benchmark's
    matrix); the backend switches it off and asks PARDISO for reproducible results."""
    from jaxgrow.solvers.pardiso import _factorisation, _load_mkl

    A, dense = _indefinite_grid(n_side=4)
    pardiso_solve(A, jnp.ones(dense.shape[0]))
    lib = _load_mkl()
    assert lib.MKL_Get_Dynamic() == 0
    f = _factorisation(np.asarray(A.rows), np.asarray(A.cols), dense.shape[0])
    assert f.iparm[33] == lib.MKL_Get_Max_Threads() >= 1
