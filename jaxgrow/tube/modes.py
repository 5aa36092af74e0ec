"""The smallest-|λ| eigenpairs of a tube Hessian: the linear-stability operator.

One sparse factorisation is reused by every iteration of block inverse iteration with
Rayleigh–Ritz (:mod:`jaxgrow.solvers.eigen`); the rigid rotation (an exact zero mode) is
deflated and the Hessian's diagonal shift ε = 1e-10 κ is removed from the eigenvalues.
Eigenvalues are in units of μ (energy μB² per unit depth over squared displacement B²).
"""

from __future__ import annotations

import jax.numpy as jnp

from ..solvers.eigen import EigenResult, smallest_eigenpairs
from ..solvers.backends import linear_solver
from ..solvers.linear import LinearSolver, SparseMatrix, sparse_matvec
from .feasibility import rotation_generator
from .params import DIAGONAL_SHIFT, TubeParams

__all__ = ["lowest_eigenpairs"]


def lowest_eigenpairs(H: SparseMatrix, n_total: int, y, params: TubeParams, k: int,
                      oversample: int = 4, max_iterations: int = 60,
                      solver: LinearSolver | str = "klu") -> EigenResult:
    """The k eigenpairs of smallest |λ| of H restricted to the real unknowns y (2N,).

    H acts on n_total ≥ 2N unknowns: the real ones first, then decoupled padding unknowns (an
    identity block, as the self-contact pattern has), which are padded in and cut off.
    ``solver``: the backend whose one factorization every inverse iteration reuses."""
    n = y.shape[0]
    solver = linear_solver(solver)
    factors = solver.factor(H, n_total)
    pad = lambda X: jnp.concatenate([X, jnp.zeros((n_total - n,) + X.shape[1:])])  # noqa: E731
    rot = rotation_generator(y, params.X)
    null = (rot / jnp.linalg.norm(rot))[:, None]
    res = smallest_eigenpairs(lambda X: sparse_matvec(H, pad(X))[:n],
                              lambda X: solver.solve_factored(factors, pad(X))[:n], n, k=k,
                              null=null, oversample=oversample, max_iterations=max_iterations)
    res = solver.release(factors, res)  # after every solve that produced res
    return res._replace(values=res.values - DIAGONAL_SHIFT * params.kappa)
