"""The ``"klu"`` backend: KLU (SuiteSparse) through ``klujax``, an XLA custom call on the CPU.

KLU factors any square sparse matrix as P·A·Q = L·U with partial pivoting after a
block-triangular and AMD ordering, without BLAS. It treats this package's symmetric Hessians as
unsymmetric and its factors do not reveal the inertia (:attr:`Factorization.n_negative` is −1).
It runs on every CPU platform. ``klujax`` switches on float64 and selects the CPU platform
when imported, so it is imported the first time a solve is traced.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp

from .linear import Factorization, LinearResult, LinearSolver, SparseMatrix

__all__ = ["KLU"]


@functools.cache
def _klujax():
    import klujax  # noqa: PLC0415  (lazy on purpose, see module doc)

    return klujax


@dataclasses.dataclass(frozen=True)
class KLU(LinearSolver):
    """KLU: analysis + factorization + solve in one custom call per solve (its fastest path
    for a new matrix); a kept factorization (:meth:`factor`) for repeated solves."""

    name = "klu"

    def _solve_primal(self, matrix: SparseMatrix, rhs):
        return _klujax().solve(matrix.rows, matrix.cols, matrix.values, rhs)

    def factor(self, matrix: SparseMatrix, n: int) -> Factorization:
        k = _klujax()
        sym = k.analyze(matrix.rows, matrix.cols, n)
        num = k.factor(matrix.rows, matrix.cols, matrix.values, sym)
        ok = jnp.all(jnp.isfinite(matrix.values))
        result = jnp.where(ok, LinearResult.SUCCESSFUL, LinearResult.NONFINITE).astype(jnp.int32)
        return Factorization((sym, num), jnp.full((), -1, jnp.int32), result)

    def solve_factored(self, factors: Factorization, rhs):
        sym, num = factors.handle
        return _klujax().solve_with_numeric(num, rhs, sym)

    def release(self, factors: Factorization, result):
        _, num = factors.handle
        if hasattr(num, "close"):  # an eager factorization owns its memory: free it now
            jax.block_until_ready(result)
            num.close()
            return result
        status = _klujax().free_numeric(num, result)
        # make the outputs depend on the release so that it is never pruned or reordered
        return jax.tree_util.tree_map(lambda a: a + 0 * status.astype(a.dtype).sum(), result)
