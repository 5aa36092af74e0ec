"""Sparse direct linear solves callable from JAX (jit, vmap, grad), float64.

The default backend is KLU through ``klujax`` (an XLA custom call on the CPU). ``klujax``
switches on float64 and selects the CPU platform when it is imported, so it is imported
lazily, the first time a solve is traced, never by ``import jaxgrow``.

A second backend, for symmetric matrices only, is Intel MKL PARDISO
(:mod:`jaxgrow.solvers.pardiso`, the optional ``pardiso`` extra): a supernodal LDLᵀ that
factorises this package's Hessians several times faster than KLU. :func:`linear_solver`
returns either by name; models take it as ``linear_solver="klu" | "pardiso"``.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

__all__ = ["SparseMatrix", "sparse_solve", "sparse_matvec", "require_float64", "factorize",
           "linear_solver", "LINEAR_SOLVERS"]


class SparseMatrix(tuple):
    """(rows, cols, values) of a COO matrix with unique coordinates; rows/cols int32."""

    __slots__ = ()

    def __new__(cls, rows, cols, values):
        return super().__new__(cls, (rows, cols, values))

    @property
    def rows(self):
        return self[0]

    @property
    def cols(self):
        return self[1]

    @property
    def values(self):
        return self[2]


jax.tree_util.register_pytree_node(
    SparseMatrix, lambda m: (tuple(m), None), lambda _, c: SparseMatrix(*c)
)


@functools.cache
def _klujax():
    import klujax  # noqa: PLC0415  (lazy on purpose, see module doc)

    return klujax


def require_float64() -> None:
    """Raise unless JAX runs in float64 (``jax.config.update('jax_enable_x64', True)``)."""
    if jnp.zeros(()).dtype != jnp.float64:
        raise RuntimeError(
            "jaxgrow solves in float64 only: call jax.config.update('jax_enable_x64', True) "
            "before building a model (the jaxgrow CLI and tests do this for you)"
        )


def sparse_solve(matrix: SparseMatrix, rhs):
    """x = A⁻¹ rhs with KLU (LU with partial pivoting; fresh factorisation each call)."""
    return _klujax().solve(matrix.rows, matrix.cols, matrix.values, rhs)


LINEAR_SOLVERS = ("klu", "pardiso")
"""Names accepted by :func:`linear_solver`."""


def linear_solver(name: str):
    """The sparse solve ``(matrix, rhs) -> A⁻¹ rhs`` of backend ``name``.

    ``"klu"``: :func:`sparse_solve` (LU with partial pivoting, any square matrix; forward and
    reverse-mode derivatives). ``"pardiso"``: :func:`jaxgrow.solvers.pardiso.pardiso_solve`
    (symmetric matrices only; reverse-mode derivatives). Raises ValueError for an unknown name
    and ImportError when PARDISO's library (the ``mkl`` wheel) is not installed."""
    if name == "klu":
        return sparse_solve
    if name == "pardiso":
        from .pardiso import _load_mkl, pardiso_solve  # noqa: PLC0415  (optional backend)

        _load_mkl()
        return pardiso_solve
    raise ValueError(f"linear_solver must be one of {', '.join(LINEAR_SOLVERS)}; got {name!r}")


def sparse_matvec(matrix: SparseMatrix, x):
    """A @ x."""
    return _klujax().dot(matrix.rows, matrix.cols, matrix.values, x)


def factorize(matrix: SparseMatrix, n: int):
    """One KLU factorisation of an n×n matrix for many solves, inside a jitted function.

    Returns (solve, free): ``solve(b)`` for b of shape (n,) or (n, k) reuses the factors;
    ``free(result)`` releases them and must be called exactly once, with every result that
    used ``solve`` passed in (so the release runs after them). Forward only (no autodiff):
    for derivatives use :func:`sparse_solve`."""
    k = _klujax()
    sym = k.analyze(matrix.rows, matrix.cols, n)
    num = k.factor(matrix.rows, matrix.cols, matrix.values, sym)

    def solve(b):
        return k.solve_with_numeric(num, b, sym)

    def free(result):
        return k.free_numeric(num, result)

    return solve, free
