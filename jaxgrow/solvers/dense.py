"""The ``"dense"`` backend: the sparse matrix densified and solved with ``jnp.linalg``.

For tiny problems and tests (at most :data:`~jaxgrow.solvers.linear.DENSE_MAX_UNKNOWNS`
unknowns; O(n³) work, O(n²) memory). The factorization is an LU with partial pivoting
(``jax.scipy.linalg.lu_factor``); the inertia is the count of negative eigenvalues of
½(A + Aᵀ) from ``eigvalsh``. Runs on any JAX platform.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import jax.scipy.linalg as jsl

from .linear import DENSE_MAX_UNKNOWNS, Factorization, LinearResult, LinearSolver, SparseMatrix

__all__ = ["Dense"]


def densify(matrix: SparseMatrix, n: int):
    """The (n, n) dense matrix of a COO ``matrix`` (duplicate coordinates are summed)."""
    if n > DENSE_MAX_UNKNOWNS:
        raise ValueError(f"the dense backend takes at most {DENSE_MAX_UNKNOWNS} unknowns; got {n}"
                         " (use linear_solver='pardiso' or 'klu')")
    return jnp.zeros((n, n), jnp.float64).at[matrix.rows, matrix.cols].add(matrix.values)


@dataclasses.dataclass(frozen=True)
class Dense(LinearSolver):
    name = "dense"
    provides_inertia = True

    def _solve_primal(self, matrix: SparseMatrix, rhs):
        # a plain solve needs no inertia: skip factor()'s eigvalsh
        return jnp.linalg.solve(densify(matrix, rhs.shape[0]), rhs)

    def factor(self, matrix: SparseMatrix, n: int) -> Factorization:
        a = densify(matrix, n)
        lu, piv = jsl.lu_factor(a)
        finite = jnp.all(jnp.isfinite(a))
        safe = jnp.where(finite, 0.5 * (a + a.T), jnp.eye(n))
        n_neg = jnp.sum(jnp.linalg.eigvalsh(safe) < 0).astype(jnp.int32)
        singular = ~jnp.all(jnp.isfinite(lu)) | jnp.any(jnp.diag(lu) == 0)
        result = jnp.where(finite & ~singular, LinearResult.SUCCESSFUL,
                           LinearResult.NONFINITE).astype(jnp.int32)
        return Factorization((lu, piv), jnp.where(finite, n_neg, -1), result)

    def solve_factored(self, factors: Factorization, rhs):
        return jsl.lu_solve(factors.handle, rhs)
