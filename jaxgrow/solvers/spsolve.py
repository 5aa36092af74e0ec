"""The ``"spsolve"`` backend: ``jax.experimental.sparse.linalg.spsolve`` (the accelerator path).

On a CUDA GPU this is cuSOLVER's sparse QR (``csrlsvqr``, METIS ordering), so the Hessian
never leaves the device; on a CPU JAX runs SciPy's ``spsolve`` through a host callback (correct,
but slower than ``"klu"`` and ``"pardiso"``, and its programs cannot be cached). The matrix is
passed as CSR: a concrete pattern is sorted row-major first; a traced one must already be (as
every pattern this package builds is). The factors are not kept between solves and do not reveal the inertia. Under ``vmap``
the batch is solved one system after the other.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from .linear import Factorization, LinearResult, LinearSolver, SparseMatrix, numpy_or_none

__all__ = ["SpSolve"]

REORDER_METIS = 3
"""cuSOLVER's fill-reducing ordering: 3 = METIS nested dissection (csrmetisnd)."""


def _csr_solve(rows, cols, values, b):
    from jax.experimental.sparse.linalg import spsolve  # noqa: PLC0415 (accelerator backend)

    n = b.shape[0]
    r_np, c_np = numpy_or_none(rows), numpy_or_none(cols)
    if r_np is not None and c_np is not None:  # a concrete pattern may come in any order
        order = np.argsort(r_np.astype(np.int64) * n + c_np, kind="stable")
        rows, cols, values = r_np[order], c_np[order], values[jnp.asarray(order)]
    indptr = jnp.concatenate([jnp.zeros(1, jnp.int32),
                              jnp.cumsum(jnp.bincount(rows, length=n)).astype(jnp.int32)])
    return spsolve(values, cols.astype(jnp.int32), indptr, b, tol=0.0, reorder=REORDER_METIS)


_sequential_solve = jax.custom_batching.sequential_vmap(_csr_solve)


@dataclasses.dataclass(frozen=True)
class SpSolve(LinearSolver):
    name = "spsolve"

    def _solve_primal(self, matrix: SparseMatrix, rhs):
        if rhs.ndim == 2:
            return jax.vmap(lambda b: self._solve_primal(matrix, b), in_axes=1, out_axes=1)(rhs)
        return _sequential_solve(matrix.rows, matrix.cols, matrix.values, rhs)

    def factor(self, matrix: SparseMatrix, n: int) -> Factorization:
        # nothing is kept: each solve_factored factors again
        ok = jnp.all(jnp.isfinite(matrix.values))
        result = jnp.where(ok, LinearResult.SUCCESSFUL, LinearResult.NONFINITE).astype(jnp.int32)
        return Factorization(matrix, jnp.full((), -1, jnp.int32), result)

    def solve_factored(self, factors: Factorization, rhs):
        return self._solve_primal(factors.handle, rhs)
