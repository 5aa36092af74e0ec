"""The interface of the sparse direct linear solvers, callable from JAX (jit, vmap, grad).

A backend is a :class:`LinearSolver`: it factors a :class:`SparseMatrix` (the symbolic
analysis is done once per sparsity pattern and reused for every new set of values), solves
with the factors, releases them, and reports for each factorization a :class:`LinearResult`
code and, where the factorization knows it, the inertia (the number of negative
eigenvalues). The Newton, continuation, stability and implicit-adjoint code is written against
this interface and never names a backend.

Backends (:data:`jaxgrow.solvers.backends.LINEAR_SOLVERS`, one module each):

- ``"pardiso"``: Intel oneMKL PARDISO through ``pardiso-mkl-jax`` (XLA FFI): supernodal
  LDLᵀ of a symmetric, possibly indefinite matrix, inertia from the factorization. x86-64.
- ``"klu"``: KLU through ``klujax`` (an XLA custom call): LU with partial pivoting of any
  square matrix, no BLAS, no inertia. Any CPU platform.
- ``"dense"``: ``jnp.linalg`` on the densified matrix, inertia from ``eigvalsh``: for tiny
  problems and tests (at most :data:`DENSE_MAX_UNKNOWNS` unknowns).
- ``"spsolve"``: ``jax.experimental.sparse.linalg.spsolve`` (cuSOLVER's sparse QR on a GPU;
  on a CPU, SciPy's ``spsolve`` through a host callback), no inertia: the accelerator backend.

:func:`jaxgrow.solvers.backends.default_linear_solver` picks the fastest that runs here and
says why; :func:`jaxgrow.solvers.backends.linear_solver` returns one by name. Every backend's
:meth:`LinearSolver.solve` is differentiable in forward and reverse mode with respect to the
matrix values and the right-hand side: the derivative of x = A⁻¹b is taken implicitly,
ẋ = A⁻¹(ḃ − Ȧx), by ``jax.lax.custom_linear_solve``, whose transposed solve is the backend's
own solve (the matrices here are symmetric).

No backend's library is imported by ``import jaxgrow``: each is imported the first time one of
its solves is traced (``klujax`` also switches JAX to float64 and the CPU platform on import).
"""

from __future__ import annotations

import dataclasses
import enum
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["SparseMatrix", "LinearResult", "Factorization", "LinearSolver", "sparse_matvec",
           "require_float64", "DENSE_MAX_UNKNOWNS", "numpy_or_none"]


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


class LinearResult(enum.IntEnum):
    """Outcome of one factorization; ``.message`` says what it means for the caller."""

    SUCCESSFUL = 0
    NONFINITE = 1
    NOT_SYMMETRIC = 2
    PATTERN = 3

    @property
    def message(self) -> str:
        return _RESULT_MESSAGES[self]


_RESULT_MESSAGES = {
    LinearResult.SUCCESSFUL: "factorized",
    LinearResult.NONFINITE: (
        "the matrix holds a non-finite value or is singular to working precision: the solution "
        "is not finite"),
    LinearResult.NOT_SYMMETRIC: (
        "the matrix is not symmetric (max |A_ij - A_ji| above 1e-8 max |A|), and this backend "
        "reads only its upper triangle: use linear_solver='klu' for an unsymmetric matrix"),
    LinearResult.PATTERN: (
        "the sparsity pattern is not structurally symmetric with every diagonal entry present, "
        "which this backend needs"),
}


class Factorization(NamedTuple):
    """The factors of one matrix (a pytree).

    Attributes:
        handle: the backend's factors (opaque).
        n_negative: () int32, number of negative eigenvalues of the matrix (its inertia), or
            −1 where the backend's factorization does not reveal it.
        result: () int32 :class:`LinearResult`.
    """

    handle: Any
    n_negative: jax.Array
    result: jax.Array


def sparse_matvec(matrix: SparseMatrix, x, n: int | None = None):
    """A @ x for x of shape (n,) or (n, k): Σ_k values_k x[cols_k] scattered to rows_k (pure
    JAX, any platform)."""
    n = x.shape[0] if n is None else n
    vals = matrix.values if x.ndim == 1 else matrix.values[:, None]
    return jax.ops.segment_sum(vals * x[matrix.cols], matrix.rows, num_segments=n)


def require_float64() -> None:
    """Raise unless JAX runs in float64 (``jax.config.update('jax_enable_x64', True)``)."""
    if jnp.zeros(()).dtype != jnp.float64:
        raise RuntimeError(
            "jaxgrow solves in float64 only: call jax.config.update('jax_enable_x64', True) "
            "before building a model (the jaxgrow CLI and tests do this for you)"
        )


DENSE_MAX_UNKNOWNS = 4000
"""Largest system the ``"dense"`` backend accepts (a 4000² float64 matrix is 128 MB)."""


@dataclasses.dataclass(frozen=True)
class LinearSolver:
    """A sparse direct solver backend (frozen configuration; all methods are traceable).

    Subclasses implement :meth:`factor`, :meth:`solve_factored` and :meth:`release`, and may
    override :meth:`_solve_primal` with a fused factor-and-solve.

    Attributes:
        name: the registry name.
        provides_inertia: whether :attr:`Factorization.n_negative` is the inertia (else −1).
        symmetric_only: whether the backend reads only the upper triangle.
    """

    name = "abstract"
    provides_inertia = False
    symmetric_only = False

    def factor(self, matrix: SparseMatrix, n: int) -> Factorization:
        """Factor the n×n ``matrix`` (analysis reused per pattern)."""
        raise NotImplementedError

    def solve_factored(self, factors: Factorization, rhs):
        """A⁻¹ rhs with the factors, rhs of shape (n,) or (n, k). Not differentiable."""
        raise NotImplementedError

    def release(self, factors: Factorization, result):
        """Free the factors after everything in ``result`` (a pytree computed with them) has
        been computed; returns ``result`` with that ordering built in. Call exactly once."""
        return result

    def _solve_primal(self, matrix: SparseMatrix, rhs):
        factors = self.factor(matrix, rhs.shape[0])
        return self.release(factors, self.solve_factored(factors, rhs))

    def solve(self, matrix: SparseMatrix, rhs):
        """x = A⁻¹ rhs, rhs of shape (n,) or (n, k), float64; differentiable (module doc)."""
        rhs = jnp.asarray(rhs, jnp.float64)
        n = rhs.shape[0]
        if rhs.ndim == 2:
            return jax.vmap(lambda b: self.solve(matrix, b), in_axes=1, out_axes=1)(rhs)
        values = jnp.asarray(matrix.values, jnp.float64)
        m = SparseMatrix(matrix.rows, matrix.cols, values)
        return jax.lax.custom_linear_solve(
            lambda v: sparse_matvec(m, v, n), rhs,
            solve=lambda _mv, b: self._solve_primal(m, b), symmetric=True)

    def inertia(self, matrix: SparseMatrix, n: int):
        """(n_negative, result) of the n×n ``matrix`` from one factorization (n_negative −1
        where the backend does not reveal it)."""
        factors = self.factor(matrix, n)
        return self.release(factors, (factors.n_negative, factors.result))

    def solve_inertia(self, matrix: SparseMatrix, rhs):
        """(x, n_negative, result): x = A⁻¹ rhs (rhs (n,)) and the inertia of A from the same
        factorization (n_negative −1 where the backend does not reveal it). Primal only (not
        differentiable): for a Newton direction, whose matrix must be positive definite."""
        factors = self.factor(matrix, rhs.shape[0])
        x = self.solve_factored(factors, jnp.asarray(rhs, jnp.float64))
        return self.release(factors, (x, factors.n_negative, factors.result))

    def near_bifurcation(self) -> "LinearSolver":
        """The backend for the systems of a path continued off a bifurcation (nearly singular
        along the critical mode's partner): this one, unless a backend knows it fails there."""
        return self

    def __call__(self, matrix: SparseMatrix, rhs):
        return self.solve(matrix, rhs)


def numpy_or_none(a):
    """``a`` as a NumPy array when it is concrete (not traced), else None."""
    return None if isinstance(a, jax.core.Tracer) else np.asarray(a)
