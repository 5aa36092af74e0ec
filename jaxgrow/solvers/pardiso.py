"""Symmetric sparse direct solves with Intel MKL PARDISO, callable from JAX (optional backend).

PARDISO factorises a real symmetric, possibly indefinite matrix (``mtype = -2``) as
P·A·Pᵀ = L·D·Lᵀ with a nested-dissection ordering (METIS), supernodes (dense BLAS-3 blocks)
and Bunch–Kaufman pivoting inside each supernode; a pivot smaller than 10⁻⁸·‖A‖ is perturbed
and the solution is corrected by iterative refinement (MKL's defaults for this matrix type).
For the Hessians of this package (2-D P1 meshes, nearly incompressible) a factorisation and
solve is three to four times faster than KLU's, which treats the same matrix as unsymmetric
and uses no BLAS (20 736 DOFs: 31 against 123 ms; ``benchmarks/README.md``).

What it needs: the ``mkl`` wheel (``pip install -e '.[pardiso]'``, x86-64 Linux and Windows),
which ships ``libmkl_rt``; this module calls its ``pardiso`` function through ``ctypes``. The
library is located, and loaded, the first time a solve runs, never at import.

How it is called from JAX: :func:`pardiso_solve` is a :func:`jax.pure_callback` (works under
``jit``; under ``vmap`` the batch is solved one system after the other) with a custom VJP, so
reverse-mode derivatives flow through it as through :func:`jaxgrow.solvers.linear.sparse_solve`.
The symbolic analysis (ordering, supernodes) depends only on the sparsity pattern and is done
once per pattern and reused by every later solve with that pattern. The matrix must be
symmetric; a matrix whose entries differ from their transposes by more than 10⁻⁸ of its
largest entry is refused with an error, because only the upper triangle is passed on.

Reproducibility: MKL's dynamic threading is switched off and PARDISO is run in its
conditional-numerical-reproducibility mode for the fixed thread count (``iparm[33]``), so a
run repeated on the same machine with the same thread count (``MKL_NUM_THREADS``) gives the
same bits. With dynamic threads a new process sometimes got a different thread count under
load, and results differing in the last bits, which past a crease can change the path.
"""

from __future__ import annotations

import ctypes
import glob
import os
import site
import sys
import threading
from ctypes.util import find_library

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["pardiso_solve", "pardiso_available", "PardisoError", "clear_pardiso_cache"]

SYMMETRY_RTOL = 1e-8
"""Largest |A_ij − A_ji| / max|A| accepted: the solver reads only the upper triangle."""

_ERRORS = {
    -1: "input inconsistent", -2: "not enough memory", -3: "reordering problem",
    -4: "zero pivot, numerical factorisation or iterative refinement problem",
    -5: "unclassified (internal) error", -6: "reordering failed", -7: "diagonal matrix is singular",
    -8: "32-bit integer overflow problem", -9: "not enough memory for out-of-core",
    -10: "error opening out-of-core files", -11: "read/write error with out-of-core files",
    -12: "pardiso_64 called from 32-bit library", -13: "interrupted by the user",
}


class PardisoError(RuntimeError):
    """PARDISO returned a non-zero error code (the message gives the code and its meaning)."""


_lib = None
_lib_lock = threading.Lock()


def _load_mkl():
    """ctypes handle to libmkl_rt, or raise ImportError saying how to install it."""
    global _lib
    with _lib_lock:
        if _lib is not None:
            return _lib
        candidates = [os.environ.get("JAXGROW_MKL_RT"), find_library("mkl_rt")]
        for prefix in (sys.prefix, site.USER_BASE):
            candidates += sorted(glob.glob(f"{prefix}/[Ll]ib*/**/*mkl_rt*", recursive=True),
                                 key=len)
        for path in candidates:
            if not path:
                continue
            try:
                lib = ctypes.CDLL(path)
                fn = lib.pardiso
            except (OSError, AttributeError):
                continue
            i32p = ctypes.POINTER(ctypes.c_int32)
            fn.argtypes = [ctypes.POINTER(ctypes.c_int64), i32p, i32p, i32p, i32p, i32p,
                           ctypes.c_void_p, i32p, i32p, i32p, i32p, i32p, i32p,
                           ctypes.c_void_p, ctypes.c_void_p, i32p]
            fn.restype = None
            # a fixed thread count: with MKL's dynamic threading on, the count (and with it the
            # order of the floating-point sums, hence the last bits) may change between runs
            lib.MKL_Set_Dynamic.argtypes = [ctypes.c_int]
            lib.MKL_Set_Dynamic(0)
            _lib = lib
            return lib
        raise ImportError(
            "the PARDISO backend needs Intel MKL's libmkl_rt: pip install 'jaxgrow[pardiso]' "
            "(the mkl wheel; x86-64), or point JAXGROW_MKL_RT at the library")


def pardiso_available() -> bool:
    """True when libmkl_rt can be loaded (the backend can run here)."""
    try:
        _load_mkl()
    except ImportError:
        return False
    return True


class _Factorisation:
    """PARDISO's handle for one sparsity pattern: the upper-triangle CSR structure, the map from
    the COO values to it, and the symbolic analysis (done on the first solve)."""

    def __init__(self, rows: np.ndarray, cols: np.ndarray, n: int):
        rows = np.asarray(rows, np.int64)
        cols = np.asarray(cols, np.int64)
        self.n = int(n)
        self.rows, self.cols = rows.copy(), cols.copy()
        upper = np.nonzero(rows <= cols)[0]
        order = np.lexsort((cols[upper], rows[upper]))
        self.take = upper[order]  # COO index of each upper-triangle CSR entry
        r, c = rows[self.take], cols[self.take]
        has_diagonal = np.zeros(self.n, bool)
        has_diagonal[rows[rows == cols]] = True
        if not has_diagonal.all():
            raise PardisoError("PARDISO needs every diagonal entry in the sparsity pattern")
        self.indptr = np.zeros(self.n + 1, np.int32)
        np.cumsum(np.bincount(r, minlength=self.n), out=self.indptr[1:])
        self.indices = c.astype(np.int32)
        # transpose map for the symmetry check: the COO index of (j, i) for each entry (i, j);
        # an entry whose transpose is not in the pattern is compared with 0 (padding entries
        # of a fixed-capacity pattern, which hold zeros)
        key = rows * self.n + cols
        sorter = np.argsort(key)
        pos = np.minimum(np.searchsorted(key, cols * self.n + rows, sorter=sorter), key.size - 1)
        tpos = sorter[pos]
        self.has_transpose = key[tpos] == cols * self.n + rows
        self.transpose = np.where(self.has_transpose, tpos, 0)
        self.pt = np.zeros(64, np.int64)
        self.iparm = np.zeros(64, np.int32)
        self.iparm[0] = 1     # use this iparm as given (an entry left at 0 means what MKL's
        #                       documentation says 0 means, not necessarily its default)
        self.iparm[1] = 2     # nested dissection (METIS)
        self.iparm[7] = 0     # two steps of iterative refinement only where pivots were
        #                       perturbed (MKL's meaning of 0): always two cost ~1/3 of a
        #                       solve on the 128×16 contact Hessian (5.5 against 3.7 ms)
        self.iparm[9] = 8     # perturb pivots below 1e-8·‖A‖
        self.iparm[20] = 1    # Bunch–Kaufman pivoting (1×1 and 2×2 pivots)
        self.iparm[33] = max(1, int(_load_mkl().MKL_Get_Max_Threads()))  # CNR: fixed threads
        self.iparm[34] = 1    # zero-based indices
        self.analysed = False
        self.lock = threading.Lock()

    def matches(self, rows, cols) -> bool:
        return np.array_equal(rows, self.rows) and np.array_equal(cols, self.cols)

    def _call(self, phase: int, data, b, x):
        lib = _load_mkl()
        i32 = lambda v: ctypes.byref(ctypes.c_int32(v))  # noqa: E731
        err = ctypes.c_int32(0)
        nrhs = 1 if b.ndim == 1 else b.shape[1]
        lib.pardiso(self.pt.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)), i32(1), i32(1),
                    i32(-2), i32(phase), i32(self.n), data.ctypes.data,
                    self.indptr.ctypes.data_as(ctypes.POINTER(ctypes.c_int32)),
                    self.indices.ctypes.data_as(ctypes.POINTER(ctypes.c_int32)),
                    None, i32(nrhs), self.iparm.ctypes.data_as(ctypes.POINTER(ctypes.c_int32)),
                    i32(0), b.ctypes.data, x.ctypes.data, ctypes.byref(err))
        return int(err.value)

    def solve(self, values: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        """x = A⁻¹ rhs for A given by its COO values; rhs (n,) or (n, k). NaN where the
        numerical factorisation failed (a zero pivot, for instance), as KLU gives."""
        values = np.asarray(values, np.float64)
        scale = float(np.max(np.abs(values))) if values.size else 0.0
        mirror = np.where(self.has_transpose, values[self.transpose], 0.0)
        asym = float(np.max(np.abs(values - mirror))) if values.size else 0.0
        if not asym <= SYMMETRY_RTOL * scale:
            if not (np.all(np.isfinite(values)) and np.all(np.isfinite(rhs))):
                return np.full(rhs.shape, np.nan)
            raise PardisoError(
                f"PARDISO backend: the matrix is not symmetric (max |A_ij - A_ji| = {asym:.3e},"
                f" max |A| = {scale:.3e}); use the KLU backend for unsymmetric matrices")
        data = np.ascontiguousarray(values[self.take])
        b = np.asfortranarray(rhs, np.float64)
        x = np.zeros_like(b, order="F")
        with self.lock:
            if not self.analysed:
                err = self._call(11, data, b, x)
                if err != 0:
                    raise PardisoError(f"PARDISO analysis failed: error {err} "
                                       f"({_ERRORS.get(err, 'unknown')})")
                self.analysed = True
            err = self._call(23, data, b, x)
        if err == -4:
            return np.full(rhs.shape, np.nan)
        if err != 0:
            raise PardisoError(f"PARDISO factorisation/solve failed: error {err} "
                               f"({_ERRORS.get(err, 'unknown')})")
        return np.ascontiguousarray(x)

    def release(self):
        if self.analysed:
            z = np.zeros(1)
            self._call(-1, np.zeros(1), z, z.copy())
            self.analysed = False


_cache: list[_Factorisation] = []
_cache_lock = threading.Lock()
MAX_PATTERNS = 8
"""Sparsity patterns whose analysis is kept (oldest released first)."""


def _factorisation(rows, cols, n) -> _Factorisation:
    rows = np.asarray(rows)
    cols = np.asarray(cols)
    with _cache_lock:
        for f in _cache:
            if f.n == n and f.matches(rows, cols):
                return f
        f = _Factorisation(rows, cols, n)
        _cache.append(f)
        while len(_cache) > MAX_PATTERNS:
            _cache.pop(0).release()
        return f


def clear_pardiso_cache() -> None:
    """Release every stored analysis and factorisation (frees MKL's memory)."""
    with _cache_lock:
        while _cache:
            _cache.pop().release()


def _host_solve(rows, cols, values, rhs):
    n = rhs.shape[0]
    return _factorisation(rows, cols, n).solve(values, rhs)


def _callback_solve(rows, cols, values, rhs):
    return jax.pure_callback(_host_solve, jax.ShapeDtypeStruct(rhs.shape, jnp.float64),
                             rows, cols, values, rhs, vmap_method="sequential")


@jax.custom_vjp
def _solve(rows, cols, values, rhs):
    return _callback_solve(rows, cols, values, rhs)


def _solve_fwd(rows, cols, values, rhs):
    x = _callback_solve(rows, cols, values, rhs)
    return x, (rows, cols, values, x)


def _solve_bwd(res, xbar):
    rows, cols, values, x = res
    bbar = _callback_solve(rows, cols, values, xbar)  # Aᵀ = A
    xx = x if x.ndim == 2 else x[:, None]
    bb = bbar if bbar.ndim == 2 else bbar[:, None]
    vbar = -jnp.sum(bb[rows] * xx[cols], axis=1)
    return (None, None, vbar, bbar)


_solve.defvjp(_solve_fwd, _solve_bwd)


def pardiso_solve(matrix, rhs):
    """x = A⁻¹ rhs for a symmetric sparse ``matrix`` (a :class:`~jaxgrow.solvers.linear.
    SparseMatrix`, COO with unique coordinates and every diagonal entry present) and rhs of
    shape (n,) or (n, k), float64, with PARDISO's LDLᵀ. Differentiable in reverse mode with
    respect to the values and rhs."""
    rhs = jnp.asarray(rhs, jnp.float64)
    return _solve(matrix.rows, matrix.cols, jnp.asarray(matrix.values, jnp.float64), rhs)
