"""What a solve will need of the machine, checked before it starts.

The estimate of peak memory is an affine fit to the peak resident memory of one growth step
(compile, assemble, factorize, solve) measured on meshes from 64×8 to 2048×128
(``benchmarks/memory.py``, results in ``benchmarks/results/memory.json``):

    bytes ≈ BASE_BYTES + PER_DOF_BYTES · n_dofs        (+ CONTACT_BASE_BYTES with self-contact)

with a margin of :data:`MARGIN` on top. A solve whose estimate exceeds the memory the system
reports as available (``MemAvailable`` of ``/proc/meminfo``; the physical memory where that
is not readable) is refused with a :class:`ValueError` before anything is allocated.
"""

from __future__ import annotations

import os

__all__ = ["BASE_BYTES", "PER_DOF_BYTES", "CONTACT_BASE_BYTES", "MARGIN", "estimate_bytes",
           "available_bytes", "check_memory", "format_bytes"]

#: the interpreter, JAX and the compiled programs (measured: 0.45–0.52 GB on the smallest meshes)
BASE_BYTES = 0.55e9
#: per degree of freedom: mesh arrays, sparse Hessian, KLU factors, Newton work arrays
PER_DOF_BYTES = 7.0e3
#: the self-contact programs and their candidate arrays
CONTACT_BASE_BYTES = 0.35e9
#: the estimate is multiplied by this before it is compared with what is available
MARGIN = 1.3


def estimate_bytes(n_dofs: int, self_contact: bool = False) -> float:
    """Estimated peak resident memory (bytes) of a growth solve with ``n_dofs`` unknowns,
    margin included."""
    base = BASE_BYTES + (CONTACT_BASE_BYTES if self_contact else 0.0)
    return MARGIN * (base + PER_DOF_BYTES * float(n_dofs))


def available_bytes() -> float | None:
    """Memory available to a new allocation (bytes), or None where it cannot be read."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return None


def format_bytes(n: float) -> str:
    """``n`` bytes as GiB or MiB with three significant figures."""
    return f"{n / 2**30:.3g} GiB" if n >= 2**30 else f"{n / 2**20:.3g} MiB"


def check_memory(n_dofs: int, self_contact: bool = False, what: str = "mesh") -> float:
    """Raise ValueError naming ``what`` when the estimate for ``n_dofs`` unknowns exceeds the
    available memory; returns the estimate (bytes)."""
    need = estimate_bytes(n_dofs, self_contact)
    have = available_bytes()
    if have is not None and need > have:
        raise ValueError(f"{what}: {n_dofs} degrees of freedom need about {format_bytes(need)} "
                         f"of memory (estimate); this machine has {format_bytes(have)} available")
    return need
