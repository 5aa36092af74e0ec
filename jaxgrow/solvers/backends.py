"""The registry of linear-solver backends: each by name, and the default for this machine.

The backends' modules (and their libraries) are imported on demand, by :func:`linear_solver`,
never by ``import jaxgrow``; see :mod:`jaxgrow.solvers.linear` for the interface they share.
"""

from __future__ import annotations

import importlib.util
import os
import platform

import jax

from .linear import LinearSolver, SparseMatrix

__all__ = ["LINEAR_SOLVERS", "linear_solver", "default_linear_solver", "sparse_solve",
           "factorize"]


LINEAR_SOLVERS = ("pardiso", "klu", "dense", "spsolve")
"""Names accepted by :func:`linear_solver`."""


def linear_solver(name: str | LinearSolver | None = None) -> LinearSolver:
    """The backend called ``name`` (None: :func:`default_linear_solver`'s choice).

    Raises ValueError for an unknown name and ImportError, saying what to install, when the
    backend's library is missing here."""
    if isinstance(name, LinearSolver):
        return name
    if name is None:
        name = default_linear_solver()[0]
    if name == "klu":
        from .klu import KLU  # noqa: PLC0415  (backends load on demand, see module doc)

        return KLU()
    if name == "pardiso":
        from .pardiso import Pardiso, check_available  # noqa: PLC0415

        check_available()
        return Pardiso()
    if name == "dense":
        from .dense import Dense  # noqa: PLC0415

        return Dense()
    if name == "spsolve":
        from .spsolve import SpSolve  # noqa: PLC0415

        return SpSolve()
    raise ValueError(f"linear_solver must be one of {', '.join(LINEAR_SOLVERS)}; got {name!r}")


def default_linear_solver() -> tuple[str, str]:
    """(name, reason): the fastest backend that runs on this machine, unless the environment
    variable ``JAXGROW_LINEAR_SOLVER`` names one (for every model built without an explicit
    ``linear_solver``: sweeps, ``jaxgrow paper``, figures).

    PARDISO on an x86-64 CPU where ``pardiso-mkl-jax`` is installed (the default install
    there): several times faster than KLU on this package's Hessians and it reports the
    inertia (``benchmarks/results/linear_solvers.json``). ``spsolve`` where JAX's default
    device is a GPU (the factorization stays on the device). KLU otherwise."""
    chosen = os.environ.get("JAXGROW_LINEAR_SOLVER")
    if chosen:
        if chosen not in LINEAR_SOLVERS:
            raise ValueError(f"JAXGROW_LINEAR_SOLVER must be one of {', '.join(LINEAR_SOLVERS)};"
                             f" got {chosen!r}")
        return chosen, "set by the environment variable JAXGROW_LINEAR_SOLVER"
    backend = jax.default_backend()
    if backend == "gpu":
        return "spsolve", "JAX's default device is a GPU: cuSOLVER's sparse solve keeps the work there"
    machine = platform.machine().lower()
    if machine not in ("x86_64", "amd64"):
        return "klu", f"PARDISO (Intel oneMKL) has no build for {platform.machine()}"
    if importlib.util.find_spec("pardiso_mkl_jax") is None:
        return "klu", "pardiso-mkl-jax is not installed (pip install pardiso-mkl-jax)"
    from .pardiso import mkl_problem  # noqa: PLC0415

    problem = mkl_problem()
    if problem:
        return "klu", f"PARDISO cannot be loaded: {problem}"
    return "pardiso", ("x86-64 CPU with oneMKL PARDISO installed: the fastest backend here, and "
                       "its factorization gives the Hessian's inertia")


def sparse_solve(matrix: SparseMatrix, rhs):
    """x = A⁻¹ rhs with KLU (the ``"klu"`` backend's :meth:`LinearSolver.solve`)."""
    return linear_solver("klu").solve(matrix, rhs)


def factorize(matrix: SparseMatrix, n: int):
    """One KLU factorization of an n×n matrix for many solves, inside a jitted function.

    Returns (solve, free): ``solve(b)`` for b of shape (n,) or (n, k) reuses the factors;
    ``free(result)`` releases them after ``result`` and must be called exactly once."""
    klu = linear_solver("klu")
    factors = klu.factor(matrix, n)
    return (lambda b: klu.solve_factored(factors, b)), (lambda r: klu.release(factors, r))
