"""Smallest-|λ| eigenpairs of sparse symmetric matrices against closed forms."""

import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrow.solvers.eigen import smallest_eigenpairs
from jaxgrow.solvers.backends import sparse_solve
from jaxgrow.solvers.linear import SparseMatrix, sparse_matvec


def shifted_laplacian(n, shift):
    """tridiag(−1, 2, −1) − shift·I: eigenvalues 2 − 2cos(jπ/(n+1)) − shift, j = 1..n,
    eigenvectors sin(ijπ/(n+1))."""
    i = np.arange(n)
    rows = np.concatenate([i, i[:-1], i[1:]])
    cols = np.concatenate([i, i[1:], i[:-1]])
    vals = np.concatenate([np.full(n, 2.0 - shift), -np.ones(n - 1), -np.ones(n - 1)])
    order = np.lexsort((cols, rows))
    return SparseMatrix(jnp.asarray(rows[order], jnp.int32), jnp.asarray(cols[order], jnp.int32),
                        jnp.asarray(vals[order]))


def exact(n, shift):
    lam = 2 - 2 * np.cos(np.arange(1, n + 1) * np.pi / (n + 1)) - shift
    return lam[np.argsort(np.abs(lam))]


def test_indefinite_sparse_matrix_closed_form():
    n, shift = 300, 5e-3  # λ_1..λ_6 < 0 < λ_7 ...: the smallest |λ| straddle zero
    A = shifted_laplacian(n, shift)
    res = smallest_eigenpairs(lambda X: sparse_matvec(A, X), lambda X: sparse_solve(A, X), n,
                              k=4, tol=1e-10, max_iterations=200)
    ref = exact(n, shift)[:4]
    np.testing.assert_allclose(np.asarray(res.values), ref, rtol=1e-8)
    assert np.sum(np.asarray(res.values) < 0) == np.sum(ref < 0) >= 1
    # eigenvectors: H v = λ v
    V = np.asarray(res.vectors)
    Hv = np.asarray(sparse_matvec(A, jnp.asarray(V)))
    assert np.max(np.abs(Hv - V * ref)) < 1e-7


def test_null_directions_are_excluded():
    n, shift = 120, 0.0
    A = shifted_laplacian(n, shift)
    v1 = np.sin(np.arange(1, n + 1) * np.pi / (n + 1))
    null = jnp.asarray((v1 / np.linalg.norm(v1))[:, None])
    res = smallest_eigenpairs(lambda X: sparse_matvec(A, X), lambda X: sparse_solve(A, X), n,
                              k=2, null=null, tol=1e-10, max_iterations=200)
    # the smallest eigenvalue (j = 1) is deflated: j = 2, 3 remain
    np.testing.assert_allclose(np.asarray(res.values), exact(n, shift)[1:3], rtol=1e-8)
    assert np.max(np.abs(np.asarray(null).T @ np.asarray(res.vectors))) < 1e-10
