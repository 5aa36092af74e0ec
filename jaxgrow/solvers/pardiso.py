"""The ``"pardiso"`` backend: Intel oneMKL PARDISO through ``pardiso-mkl-jax`` (XLA FFI).

PARDISO factors a real symmetric, possibly indefinite matrix (``mtype = -2``) as
P·A·Pᵀ = L·D·Lᵀ with a nested-dissection ordering (METIS), supernodes (dense BLAS-3 blocks) and
Bunch–Kaufman pivoting inside each supernode; a pivot below 10⁻⁸·‖A‖ is perturbed, and two
steps of iterative refinement follow only where a pivot was (``iparm[7] = 0``). By Sylvester's
law of inertia the signs of D's eigenvalues are those of A's, so every factorization reports
the number of negative eigenvalues (``iparm[22]``) at no extra cost.

The calls are XLA FFI custom calls, so the programs that contain them enter JAX's persistent
compile cache, and they run under ``jit`` and ``vmap`` (a batch of matrices is factored one
after the other, sharing one analysis). The symbolic analysis (ordering, supernodes) depends
only on the sparsity pattern here (no scaling or matching for symmetric matrices): it is keyed
by the pattern alone, computed on the first solve with that pattern and reused by every later
solve with it, even one of another process's compiled program.

Reproducibility: MKL's dynamic threading is switched off and PARDISO runs in its
conditional-numerical-reproducibility mode for the fixed thread count (``iparm[33]``), so a
run repeated on the same machine with the same ``MKL_NUM_THREADS`` gives the same bits.

Every solve here is one call that factors and solves (phase 23): the factors live with the
pattern's analysis and are replaced by the next factorization of that pattern. A factorization
kept for many solves (:meth:`Pardiso.factor`, the eigen-solver's) is KLU's, with PARDISO's
inertia: ``pardiso-mkl-jax``'s solves against kept factors (phase 33) corrupted the heap on a
bifurcating branch of the tube (``notebooks/bifurcation.ipynb`` aborted under
``MALLOC_CHECK_=3`` inside the eigen-solver, and ran through with KLU's kept factors). On some
machines (an AMD EPYC among them) its factor-and-solve calls corrupt the heap too while a path
is continued off a bifurcation (``malloc_consolidate(): invalid chunk size``), so continuation
along a switched branch solves with KLU (:meth:`Pardiso.near_bifurcation`). Derivatives
(:meth:`~jaxgrow.solvers.linear.LinearSolver.solve`) are implicit, and the adjoint solve
factors the matrix again (the analysis reused) rather than solving with factors kept from the
forward pass: between the two passes other matrices with the same pattern (the rest of a
Newton solve) may have replaced them (a phase-33 solve then silently uses the other matrix).

Only the upper triangle is passed to PARDISO, so the pattern must be structurally symmetric
with every diagonal entry present, and the values symmetric to 10⁻⁸ of the largest entry;
otherwise the solution is NaN and the factorization's result says why.
"""

from __future__ import annotations

import dataclasses
import functools
import os

import jax.numpy as jnp
import numpy as np

from .klu import KLU
from .linear import Factorization, LinearResult, LinearSolver, SparseMatrix, numpy_or_none

__all__ = ["Pardiso", "check_available", "mkl_problem", "mkl_threads", "SYMMETRY_RTOL",
           "upper_structure"]

SYMMETRY_RTOL = 1e-8
"""Largest |A_ij − A_ji| / max|A| accepted: PARDISO reads only the upper triangle."""

FACTOR_CACHE = 8
"""Factorizations kept (one per sparsity pattern; a self-contact run makes a new pattern at
each candidate rebuild, and at 80k unknowns one set of factors is ~100 MB); an evicted one is
analysed again on its next use."""


@functools.cache
def _pmj():
    """The ``pardiso_mkl_jax`` module with MKL's dynamic threading switched off, and its cache
    of factorizations (one per sparsity pattern, each holding its factors) bounded by
    :data:`FACTOR_CACHE` unless ``PARDISO_MKL_JAX_FACTOR_CACHE`` says otherwise."""
    os.environ.setdefault("PARDISO_MKL_JAX_FACTOR_CACHE", str(FACTOR_CACHE))
    import pardiso_mkl_jax  # noqa: PLC0415  (optional backend, loaded on first use)
    from pardiso_mkl_jax import _mkl_loader  # noqa: PLC0415

    _mkl_loader.libmkl_rt.MKL_Set_Dynamic(0)
    return pardiso_mkl_jax


@functools.cache
def mkl_problem() -> str:
    """Why PARDISO cannot run here ('' when it can)."""
    try:
        _pmj()
    except (ImportError, OSError, AttributeError) as e:
        return f"{type(e).__name__}: {e}"
    return ""


def check_available() -> None:
    """Raise ImportError, saying what to install, unless the backend can run here."""
    problem = mkl_problem()
    if problem:
        raise ImportError(
            "linear_solver='pardiso' needs pardiso-mkl-jax and Intel oneMKL (x86-64; both come "
            f"with the default install there: pip install pardiso-mkl-jax); here: {problem}")


def mkl_threads() -> int:
    """The fixed number of threads PARDISO factors with (``MKL_NUM_THREADS``, else the cores)."""
    from pardiso_mkl_jax import _mkl_loader  # noqa: PLC0415

    _pmj()
    return max(1, int(_mkl_loader.libmkl_rt.MKL_Get_Max_Threads()))


@functools.cache
def _options() -> tuple:
    """iparm overlay (0-based): refinement only after perturbed pivots; CNR, fixed threads."""
    return ((7, 0), (33, mkl_threads()))


class UpperStructure(tuple):
    """(take, indptr, indices, transpose, ok): the upper triangle of a COO pattern as CSR.

    take (n_up,): COO index of each upper-triangle CSR entry; indptr (n+1,), indices (n_up,)
    int32; transpose (nnz,): COO index of each entry's transpose; ok: () bool, the pattern is
    structurally symmetric with every diagonal entry (n_up = (nnz + n)/2)."""

    __slots__ = ()


def upper_structure(rows, cols, n: int) -> UpperStructure:
    """:class:`UpperStructure` of a COO pattern with unique coordinates of an n×n matrix.

    Concrete rows/cols (NumPy, or closure constants) may come in any order; traced ones must
    be row-major sorted (as every pattern this package builds is), else ``ok`` is false. The
    sizes are static either way."""
    nnz = int(rows.shape[0])
    if (nnz + n) % 2:
        raise ValueError(f"the PARDISO backend needs a structurally symmetric pattern with "
                         f"every diagonal entry; nnz = {nnz} and n = {n} cannot be one")
    n_up = (nnz + n) // 2
    r_np, c_np = numpy_or_none(rows), numpy_or_none(cols)
    if r_np is not None and c_np is not None:
        return _upper_structure_numpy(r_np.astype(np.int64), c_np.astype(np.int64), n, n_up)
    rows, cols = jnp.asarray(rows), jnp.asarray(cols)
    r64, c64 = rows.astype(jnp.int64), cols.astype(jnp.int64)
    key = r64 * n + c64
    tkey = c64 * n + r64
    upper = r64 <= c64
    take = jnp.nonzero(upper, size=n_up, fill_value=0)[0]
    tpos = jnp.clip(jnp.searchsorted(key, tkey), 0, nnz - 1)
    ok = (jnp.all(key[1:] > key[:-1]) & (jnp.sum(upper) == n_up) & jnp.all(key[tpos] == tkey)
          & (jnp.sum(r64 == c64) == n))
    indptr = jnp.concatenate([jnp.zeros(1, jnp.int32),
                              jnp.cumsum(jnp.bincount(rows[take], length=n)).astype(jnp.int32)])
    return UpperStructure((take.astype(jnp.int32), indptr, cols[take].astype(jnp.int32),
                           tpos.astype(jnp.int32), ok))


def _upper_structure_numpy(r, c, n, n_up):
    key = r * n + c
    order = np.argsort(key, kind="stable")
    ks = key[order]
    upper_sorted = order[(r <= c)[order]]  # COO indices of upper entries, CSR order
    ok = bool(upper_sorted.size == n_up) and bool(np.sum(r == c) == n)
    take = np.resize(upper_sorted, n_up) if upper_sorted.size else np.zeros(n_up, np.int64)
    pos = np.clip(np.searchsorted(ks, c * n + r), 0, key.size - 1)
    ok = ok and bool(np.all(ks[pos] == c * n + r))
    tpos = order[pos]
    indptr = np.concatenate([[0], np.cumsum(np.bincount(r[take], minlength=n))]).astype(np.int32)
    return UpperStructure((jnp.asarray(take, jnp.int32), jnp.asarray(indptr),
                           jnp.asarray(c[take], jnp.int32), jnp.asarray(tpos, jnp.int32),
                           jnp.asarray(ok)))


def _prepared(matrix: SparseMatrix, n: int):
    """(indptr, indices, upper values, analysis token, result code) of ``matrix``."""
    pmj = _pmj()
    from pardiso_mkl_jax import primitive  # noqa: PLC0415

    take, indptr, indices, tpos, ok = upper_structure(matrix.rows, matrix.cols, n)
    v = jnp.asarray(matrix.values, jnp.float64)
    scale = jnp.max(jnp.abs(v))
    asym = jnp.max(jnp.abs(v - v[tpos]))
    finite = jnp.all(jnp.isfinite(v))
    result = jnp.where(~ok, LinearResult.PATTERN, jnp.where(
        ~finite, LinearResult.NONFINITE, jnp.where(
            asym > SYMMETRY_RTOL * scale, LinearResult.NOT_SYMMETRIC,
            LinearResult.SUCCESSFUL))).astype(jnp.int32)
    # a refused matrix is replaced by the identity on its pattern, so PARDISO never sees it
    eye = jnp.where(jnp.asarray(matrix.rows)[take] == jnp.asarray(matrix.cols)[take], 1.0, 0.0)
    vals = jnp.where(result == LinearResult.SUCCESSFUL, v[take], eye)
    # the analysis is keyed by content: a pattern-only stand-in for the values makes it one
    # analysis per pattern (values do not enter it, see module doc)
    token, _ = primitive.analyze(indptr, indices, jnp.ones(indices.shape, jnp.float64),
                                 matrix_type=pmj.MatrixType.REAL_SYMMETRIC_INDEFINITE,
                                 options=_options())
    return indptr, indices, vals, token, result


def _nan_unless(result, x):
    return jnp.where(result == LinearResult.SUCCESSFUL, x, jnp.nan)


@dataclasses.dataclass(frozen=True)
class Pardiso(LinearSolver):
    """oneMKL PARDISO, symmetric indefinite LDLᵀ with inertia (module doc)."""

    name = "pardiso"
    provides_inertia = True
    symmetric_only = True

    def _solve_primal(self, matrix: SparseMatrix, rhs):
        from pardiso_mkl_jax import primitive  # noqa: PLC0415

        n = rhs.shape[0]
        indptr, indices, vals, token, result = _prepared(matrix, n)
        b = rhs[None, :] if rhs.ndim == 1 else rhs.T
        x, _, _ = primitive.factor_and_solve_stateful(
            token, indptr, indices, vals, jnp.asarray(b, jnp.float64),
            matrix_type=_pmj().MatrixType.REAL_SYMMETRIC_INDEFINITE, options=_options())
        x = x[0] if rhs.ndim == 1 else x.T
        return _nan_unless(result, x)

    def solve_inertia(self, matrix: SparseMatrix, rhs):
        """(x, n_negative, result) from one phase-23 call: the LDLᵀ's inertia is iparm[22]."""
        from pardiso_mkl_jax import primitive  # noqa: PLC0415

        n = rhs.shape[0]
        indptr, indices, vals, token, result = _prepared(matrix, n)
        x, iparm, _ = primitive.factor_and_solve_stateful(
            token, indptr, indices, vals, jnp.asarray(rhs, jnp.float64)[None, :],
            matrix_type=_pmj().MatrixType.REAL_SYMMETRIC_INDEFINITE, options=_options())
        n_neg = jnp.where(result == LinearResult.SUCCESSFUL, iparm[22], -1).astype(jnp.int32)
        return _nan_unless(result, x[0]), n_neg, result

    def inertia(self, matrix: SparseMatrix, n: int):
        """(n_negative, result) from one LDLᵀ factorization (and a solve with b = 0)."""
        return self._factor_inertia(matrix, n)

    def _factor_inertia(self, matrix: SparseMatrix, n: int):
        _, n_neg, result = self.solve_inertia(matrix, jnp.zeros((n,), jnp.float64))
        return n_neg, result

    def factor(self, matrix: SparseMatrix, n: int) -> Factorization:
        """A kept factorization for repeated solves: KLU's factors (see the module doc), with
        the inertia and result code of PARDISO's LDLᵀ of the same matrix."""
        n_neg, result = self._factor_inertia(matrix, n)
        kept = _KLU.factor(matrix, n)
        return Factorization(kept, n_neg, result)

    def solve_factored(self, factors: Factorization, rhs):
        return _nan_unless(factors.result, _KLU.solve_factored(factors.handle, rhs))

    def release(self, factors: Factorization, result):
        return _KLU.release(factors.handle, result)

    def near_bifurcation(self) -> LinearSolver:
        """KLU: PARDISO's solves corrupted the heap off a bifurcation (module doc)."""
        return _KLU


_KLU = KLU()
